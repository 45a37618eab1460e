"""The argument parser of ``ccdmpc``: every subcommand, its arguments and its defaults."""

from __future__ import annotations

import argparse

from ccdmpc.cli import commands
from ccdmpc.study.reader import ROLES

#: The parser's description (the first line of :mod:`ccdmpc.cli`'s docstring).
DESCRIPTION = ("Command line: ``ccdmpc model``, ``simulate``, ``optimize``, ``status``, "
               "``tables``, ...")


def _run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--store", default="results/studies.sqlite")
    parser.add_argument("--tolerances", nargs="+", type=float, metavar="TOL",
                        help="plant rtol = atol of the reruns (default 2e-6 3e-6 5e-6 7e-6)")
    parser.add_argument("--workers", type=int, default=2, help="closed loops at a time")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs, stored or to run, and run nothing")


def _role_options(parser: argparse.ArgumentParser, extra: tuple[str, ...] = ()) -> None:
    for role in (*ROLES, *extra):
        parser.add_argument(f"--{role.replace('_', '-')}", dest=role, default=role,
                            help=f"name of the {role.replace('_', '-')} study (default "
                                 f"{role})")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ccdmpc`` command."""
    parser = argparse.ArgumentParser(prog="ccdmpc", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("model", help="describe a problem's composed model")
    p.add_argument("problem", help="problem name (e.g. hev) or folder (problems/hev)")
    p.add_argument("--picture", help="write a picture of the composed graph here (PNG)")
    p.set_defaults(func=commands.cmd_model)

    p = sub.add_parser("simulate", help="run one closed-loop evaluation from a manifest "
                       "(one closed loop per cycle of a manifest with several cycles)")
    p.add_argument("manifest")
    p.add_argument("--cycle", help="drive-cycle CSV (time_s,speed_mps) or built-in name, run "
                                   "instead of the manifest's cycle or cycles")
    p.add_argument("--until", type=float, help="stop after this many seconds of the cycle "
                                               "(one cycle only)")
    p.add_argument("--out", help="folder for metrics.json, trajectories and the figure (with "
                                 "several cycles: OUT/<cycle>/ each, the aggregate "
                                 "OUT/metrics.json)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=commands.cmd_simulate)

    p = sub.add_parser("optimize", help="run (or resume) a co-design study from a manifest")
    p.add_argument("manifest")
    p.add_argument("--resume", action="store_true",
                   help="continue the study of this name in the store (after a crash or kill)")
    p.add_argument("--workers", type=int, help="evaluations at a time (overrides the manifest)")
    p.add_argument("--store", help="SQLite store file (overrides the manifest)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=commands.cmd_optimize)

    p = sub.add_parser("tables", help="Tables 3-5 and Figures 7a/7b/Pareto from the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.add_argument("--out", default="results", help="writes OUT/tables and OUT/figures")
    p.add_argument("--so-far", dest="so_far", action="append", default=[], metavar="STUDY",
                   help="also list every stored evaluation of STUDY, finished generations "
                        "or not (OUT/tables/STUDY_so_far.md); repeatable")
    p.add_argument("--causes", default=None,
                   help="the measured causes of differences from the paper that "
                        "OUT/studies.md cites (TOML, [[cause]] figures/designs/text; "
                        "default OUT/causes.toml, none if missing)")
    p.add_argument("--trajectories", action="store_true",
                   help="also re-simulate the best designs into OUT/trajectories/*/ CSVs "
                        "(every state; one closed loop per design)")
    _role_options(p, ("robust",))
    p.set_defaults(func=commands.cmd_tables)

    p = sub.add_parser("report", help="one study's best design beside its initial one, "
                       "with the reruns' spread and the convergence (Markdown)")
    p.add_argument("study")
    p.add_argument("--store", default="results/studies.sqlite")
    p.add_argument("--out", required=True, help="the .md file to write")
    p.set_defaults(func=commands.cmd_report)

    p = sub.add_parser("reruns", help="rerun every design the tables report with the plant "
                       "at other tolerances, and re-simulate the four best designs for "
                       "Figs. 5-6, into the store (resumable)")
    _run_options(p)
    p.add_argument("--no-figures", action="store_true",
                   help="only the tolerance reruns, not the Figs. 5-6 re-simulations")
    _role_options(p)
    p.set_defaults(func=commands.cmd_reruns)

    p = sub.add_parser("cross-evaluate", help="run the best design of each study on each "
                       "drive cycle alone, at its plant tolerance and four reruns, into the "
                       "store (resumable; the report: ccdmpc tables)")
    _run_options(p)
    p.add_argument("--studies", nargs="+", metavar="STUDY", help="the studies (default "
                   "plant_only sequential simultaneous robust)")
    p.add_argument("--cycles", nargs="+", metavar="CYCLE", help="built-in names or CSV "
                   "paths (default udds hwfet us06)")
    p.set_defaults(func=commands.cmd_cross_evaluate)

    p = sub.add_parser("export-store", help="append the store's new and changed rows to a "
                       "text export (JSON lines)")
    p.add_argument("store", help="SQLite store file")
    p.add_argument("out", help="export file (created if missing; e.g. results/studies.jsonl)")
    p.set_defaults(func=commands.cmd_export_store)

    p = sub.add_parser("import-store", help="build a store from its text export")
    p.add_argument("export", help="export file written by export-store")
    p.add_argument("store", help="SQLite store file to write")
    p.add_argument("--replace", action="store_true",
                   help="replace an existing store (its rows become the export's)")
    p.set_defaults(func=commands.cmd_import_store)

    p = sub.add_parser("prune-store", help="delete the rows of other evaluation versions "
                       "from a store, then VACUUM it")
    p.add_argument("store", help="SQLite store file")
    p.add_argument("--keep-version", required=True, metavar="VERSION",
                   help="evaluation version to keep: 'current' (this code's), a full one "
                        "as stored in code_version, or its declared part (e.g. 10)")
    p.add_argument("--dry-run", action="store_true", help="only count what would go")
    p.set_defaults(func=commands.cmd_prune_store)

    p = sub.add_parser("explore", help="Pareto front of an NSGA-II study, its compromise "
                       "choice (Eq. 4) and trade-off figures")
    p.add_argument("study", help="name of a multi-objective (nsga2) study in the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.add_argument("--weights", nargs="+", metavar="W",
                   help="one weight >= 0 per study objective, in its order (e.g. 0.5,0.5 or "
                        "0.5 0.5; default: the study manifest's w_st, w_sc, w_en, w_size)")
    p.add_argument("--m", default="4", help="compromise-programming exponent, integer >= 1 "
                                            "(default 4, as in the paper)")
    p.add_argument("--pool", nargs="+", metavar="STUDY",
                   help="other studies of the same evaluation whose successful designs "
                        "compete for the front (e.g. plant_only sequential simultaneous)")
    p.add_argument("--out", help="output folder (default results/explore/STUDY)")
    p.add_argument("--resimulate", metavar="INDEX",
                   help="also re-simulate row INDEX of front.csv (or 'compromise': the "
                        "compromise pick's row): OUT/resimulated_INDEX/")
    p.set_defaults(func=commands.cmd_explore)

    p = sub.add_parser("status", help="how far a study is (also while it runs elsewhere)")
    p.add_argument("study", help="name of the study in the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.set_defaults(func=commands.cmd_status)

    p = sub.add_parser("robustness", help="tolerance reruns of sampled designs and phi_3 "
                       "sweeps over a full cycle: the roughness report (resumable)")
    p.add_argument("manifest", nargs="?", default="experiments/robustness/robustness.toml")
    p.add_argument("--out", default="results/robustness", help="runs go to OUT/runs/")
    p.add_argument("--report", default="results/robustness.md")
    p.add_argument("--workers", type=int, help="closed loops at a time (default: manifest)")
    p.set_defaults(func=commands.cmd_robustness)

    p = sub.add_parser("validate-cycles", help="a problem's base design over several drive "
                       "cycles, rerun at other plant tolerances, beside a comparison "
                       "problem's: the cross-cycle validation report (resumable; e.g. "
                       "experiments/bev/validation.toml)")
    p.add_argument("manifest", help="cross-cycle validation manifest (TOML)")
    p.add_argument("--out", required=True, help="run records go to OUT/runs/")
    p.add_argument("--report", required=True, help="the report (markdown) to write")
    p.add_argument("--workers", type=int, help="closed loops at a time (default: manifest)")
    p.add_argument("--until", type=float, help="cut every closed loop after this many "
                                               "seconds of its cycle (a quick look)")
    p.set_defaults(func=commands.cmd_validate_cycles)

    p = sub.add_parser("run-main", help="the main job: the Section V.B validation")
    p.add_argument("--manifest", default="experiments/validate_base.toml")
    p.add_argument("--out", default="results")
    p.add_argument("--until", type=float, default=None)
    p.add_argument("--variants", default="experiments/validation",
                   help="folder of variant manifests run beside it (ablation, tolerance "
                        "reruns, a second design); '' for none")
    p.set_defaults(func=commands.cmd_run_main)
    return parser
