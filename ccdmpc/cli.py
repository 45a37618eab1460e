"""Command line: ``ccdmpc model``, ``simulate``, ``optimize``, ``status``, ``tables``, ...

Bad input (manifest, cycle, problem, output folder) ends with one line on stderr naming
the file, the field and what was expected, and exit code 2 - never a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ccdmpc.closedloop.cycle import CycleError
from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.problem import ProblemError
from ccdmpc.results.explore import ExploreError
from ccdmpc.study.cross_evaluation import CrossEvaluationError
from ccdmpc.study.executors import ExecutionError
from ccdmpc.study.manifest import ManifestError
from ccdmpc.study.reader import ROLES, StoreReader
from ccdmpc.study.resimulate import ResimulationError
from ccdmpc.study.store import StoreError

USER_ERRORS = (ManifestError, CycleError, ProblemError, ModelDeclarationError, StoreError,
               ExploreError, ResimulationError, CrossEvaluationError)


class OutputError(ValueError):
    """An output folder cannot be created or written."""


def ensure_writable(folder: str | Path) -> Path:
    """Create ``folder`` if needed and check that it can be written, or raise OutputError."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create output folder ({exc.strerror})") from None
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{folder}: output folder is not writable")
    return folder


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise OutputError(f"--workers must be >= 1, got {workers}")


def _cmd_model(args) -> int:
    from ccdmpc.results.describe import describe_model

    print(describe_model(args.problem, picture=args.picture))
    return 0


def _cmd_simulate(args) -> int:
    from ccdmpc.study.simulate import simulate_manifest

    out = ensure_writable(args.out) if args.out else None
    simulate_manifest(args.manifest, out=out, cycle=args.cycle, until_s=args.until,
                      progress=not args.quiet)
    return 0


def _cmd_run_main(args) -> int:
    from ccdmpc.study.validation import run_validation

    run_validation(Path(args.manifest), Path(args.out), until_s=args.until,
                   variants=Path(args.variants) if args.variants else None)
    return 0


def _cmd_optimize(args) -> int:
    from ccdmpc.study.optimize import run_study

    _check_workers(args.workers)
    run_study(args.manifest, resume=args.resume, workers=args.workers, store_path=args.store,
              progress=not args.quiet)
    return 0


def _cmd_tables(args) -> int:
    from ccdmpc.results.tables import write_tables

    StoreReader(args.store).close()  # a missing or foreign store: nothing written
    out = ensure_writable(args.out)
    written = write_tables(args.store, out, names=_study_names(args))
    print("\n".join(f"wrote {path}" for path in written))
    if out / "robust.md" not in written:  # the cross-evaluation report
        print(f"{out / 'robust.md'}: not run (study {args.robust!r} is not in the store)")
    from ccdmpc.results.partial import partial_study_report

    for study in args.so_far:
        path = partial_study_report(Path(args.store), study,
                                    out / "tables" / f"{study}_so_far.md")
        print(f"wrote {path}")
    if args.trajectories:
        from ccdmpc.study.trajectories import write_trajectories

        for path in write_trajectories(args.store, out, names=_study_names(args)):
            print(f"wrote {path}")
    return 0


def _cmd_explore(args) -> int:
    from ccdmpc.results import explore

    front = explore.load_front(args.store, args.study)  # every input is checked first
    choice = explore.compromise(front, explore.parse_weights(args.weights, front),
                                explore.parse_m(args.m))
    plan = None
    if args.resimulate is not None:
        from ccdmpc.study.resimulate import prepare

        plan = prepare(front.study, front.record["manifest_path"], front.rows,
                       front.objectives, args.resimulate)
    out = ensure_writable(args.out or Path("results") / "explore" / args.study)
    print(explore.summary(front, choice))
    for path in explore.write_explore(front, choice, out):
        print(f"wrote {path}")
    if plan is not None:
        from ccdmpc.study.resimulate import run

        for path in run(plan, out):
            print(f"wrote {path}")
    return 0


def _cmd_status(args) -> int:
    from ccdmpc.study.status import status_report

    print(status_report(args.store, args.study))
    return 0


def _cmd_export_store(args) -> int:
    from ccdmpc.study.store_export import export_store, summary_line

    print(summary_line(export_store(args.store, args.out), args.store, args.out))
    return 0


def _cmd_import_store(args) -> int:
    from ccdmpc.study.store_export import import_store

    counts = import_store(args.export, args.store, replace=args.replace)
    print(f"wrote {args.store} from {args.export}: "
          + ", ".join(f"{table} {n}" for table, n in counts.items()))
    return 0


def _cmd_prune_store(args) -> int:
    from ccdmpc.study.store_prune import prune_lines

    print("\n".join(prune_lines(args.store, args.keep_version, dry_run=args.dry_run)))
    return 0


def _run_arguments(args, default_tolerances) -> tuple[float, ...]:
    """Check --workers, --tolerances and --store; returns the tolerances."""
    _check_workers(args.workers)
    tolerances = tuple(args.tolerances or default_tolerances)
    if min(tolerances) <= 0:
        raise OutputError(f"--tolerances: expected numbers > 0, got {list(tolerances)}")
    StoreReader(args.store).close()
    return tolerances


def _cmd_reruns(args) -> int:
    from ccdmpc.study.reruns import TOLERANCES, describe, plan_reruns, run_reruns

    plan = plan_reruns(args.store, _study_names(args), _run_arguments(args, TOLERANCES))
    print("\n".join(describe(plan)))
    if not args.dry_run:
        print(f"ran {run_reruns(plan, workers=args.workers)} reruns")
    return 0


def _cmd_cross_evaluate(args) -> int:
    from ccdmpc.study import cross_evaluation as cross

    plan = cross.plan_cross_evaluation(args.store, args.studies or cross.STUDIES, args.cycles,
                                       _run_arguments(args, cross.TOLERANCES))
    print("\n".join(cross.describe(plan)))
    if not args.dry_run:
        cross.run_cross_evaluation(plan, workers=args.workers)
    return 0


def _study_names(args) -> dict:
    return {role: getattr(args, role, None) for role in (*ROLES, "robust")}


def _cmd_robustness(args) -> int:
    import time

    from ccdmpc.results.robustness_report import divergence_lines, report_header, write_report
    from ccdmpc.study.robustness import load_manifest, run_all

    manifest = load_manifest(args.manifest)
    out = ensure_writable(args.out)
    t0 = time.perf_counter()
    records = run_all(manifest, out, workers=args.workers)
    header = report_header(manifest, args.manifest, out, records, time.perf_counter() - t0)
    extra = divergence_lines(out / "runs", manifest.divergence_designs,
                             manifest.divergence_tolerance)
    met = write_report(out / "runs", Path(args.report), header, extra)
    print(f"wrote {args.report}: every target {'met' if met else 'NOT met'}")
    return 0


def _cmd_validate_cycles(args) -> int:
    import time

    from ccdmpc.results.cycle_validation_report import write_report
    from ccdmpc.study.cycle_validation import run_all
    from ccdmpc.study.cycle_validation_manifest import load_cycle_validation

    _check_workers(args.workers)
    if args.until is not None and not args.until > 0:
        raise OutputError(f"--until must be > 0, got {args.until}")
    manifest = load_cycle_validation(args.manifest)
    out = ensure_writable(args.out)
    ensure_writable(Path(args.report).parent)
    t0 = time.perf_counter()
    run_all(manifest, out, workers=args.workers, until_s=args.until)
    command = (f"ccdmpc validate-cycles {args.manifest} --out {args.out} --report "
               f"{args.report}" + ("" if args.until is None else f" --until {args.until:g}"))
    met = write_report(manifest, out / "runs", Path(args.report), time.perf_counter() - t0,
                       command)
    print(f"wrote {args.report}: every target {'met' if met else 'NOT met'}")
    return 0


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
    parser = argparse.ArgumentParser(prog="ccdmpc", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("model", help="describe a problem's composed model")
    p.add_argument("problem", help="problem name (e.g. hev) or folder (problems/hev)")
    p.add_argument("--picture", help="write a picture of the composed graph here (PNG)")
    p.set_defaults(func=_cmd_model)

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
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("optimize", help="run (or resume) a co-design study from a manifest")
    p.add_argument("manifest")
    p.add_argument("--resume", action="store_true",
                   help="continue the study of this name in the store (after a crash or kill)")
    p.add_argument("--workers", type=int, help="evaluations at a time (overrides the manifest)")
    p.add_argument("--store", help="SQLite store file (overrides the manifest)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("tables", help="Tables 3-5 and Figures 7a/7b/Pareto from the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.add_argument("--out", default="results", help="writes OUT/tables and OUT/figures")
    p.add_argument("--so-far", dest="so_far", action="append", default=[], metavar="STUDY",
                   help="also list every stored evaluation of STUDY, finished generations "
                        "or not (OUT/tables/STUDY_so_far.md); repeatable")
    p.add_argument("--trajectories", action="store_true",
                   help="also re-simulate the best designs: OUT/trajectories/*/ CSVs and "
                        "Figs. 5-6 (one closed loop per design)")
    _role_options(p, ("robust",))
    p.set_defaults(func=_cmd_tables)

    p = sub.add_parser("reruns", help="rerun every design the tables report with the plant "
                       "at other tolerances, into the store (resumable)")
    _run_options(p)
    _role_options(p)
    p.set_defaults(func=_cmd_reruns)

    p = sub.add_parser("cross-evaluate", help="run the best design of each study on each "
                       "drive cycle alone, at its plant tolerance and four reruns, into the "
                       "store (resumable; the report: ccdmpc tables)")
    _run_options(p)
    p.add_argument("--studies", nargs="+", metavar="STUDY", help="the studies (default "
                   "plant_only sequential simultaneous robust)")
    p.add_argument("--cycles", nargs="+", metavar="CYCLE", help="built-in names or CSV "
                   "paths (default udds hwfet us06)")
    p.set_defaults(func=_cmd_cross_evaluate)

    p = sub.add_parser("export-store", help="append the store's new and changed rows to a "
                       "text export (JSON lines)")
    p.add_argument("store", help="SQLite store file")
    p.add_argument("out", help="export file (created if missing; e.g. results/studies.jsonl)")
    p.set_defaults(func=_cmd_export_store)

    p = sub.add_parser("import-store", help="build a store from its text export")
    p.add_argument("export", help="export file written by export-store")
    p.add_argument("store", help="SQLite store file to write")
    p.add_argument("--replace", action="store_true",
                   help="replace an existing store (its rows become the export's)")
    p.set_defaults(func=_cmd_import_store)

    p = sub.add_parser("prune-store", help="delete the rows of other evaluation versions "
                       "from a store, then VACUUM it")
    p.add_argument("store", help="SQLite store file")
    p.add_argument("--keep-version", required=True, metavar="VERSION",
                   help="evaluation version to keep: 'current' (this code's), a full one "
                        "as stored in code_version, or its declared part (e.g. 10)")
    p.add_argument("--dry-run", action="store_true", help="only count what would go")
    p.set_defaults(func=_cmd_prune_store)

    p = sub.add_parser("explore", help="Pareto front of an NSGA-II study, its compromise "
                       "choice (Eq. 4) and trade-off figures")
    p.add_argument("study", help="name of a multi-objective (nsga2) study in the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.add_argument("--weights", nargs="+", metavar="W",
                   help="one weight >= 0 per study objective, in its order (e.g. 0.5,0.5 or "
                        "0.5 0.5; default: the study manifest's w_st, w_sc, w_en, w_size)")
    p.add_argument("--m", default="4", help="compromise-programming exponent, integer >= 1 "
                                            "(default 4, as in the paper)")
    p.add_argument("--out", help="output folder (default results/explore/STUDY)")
    p.add_argument("--resimulate", metavar="INDEX",
                   help="also re-simulate row INDEX of front.csv: OUT/resimulated_INDEX/")
    p.set_defaults(func=_cmd_explore)

    p = sub.add_parser("status", help="how far a study is (also while it runs elsewhere)")
    p.add_argument("study", help="name of the study in the store")
    p.add_argument("--store", default="results/studies.sqlite")
    p.set_defaults(func=_cmd_status)

    p = sub.add_parser("robustness", help="tolerance reruns of sampled designs and phi_3 "
                       "sweeps over a full cycle: the roughness report (resumable)")
    p.add_argument("manifest", nargs="?", default="experiments/robustness/robustness.toml")
    p.add_argument("--out", default="results/robustness", help="runs go to OUT/runs/")
    p.add_argument("--report", default="results/robustness.md")
    p.add_argument("--workers", type=int, help="closed loops at a time (default: manifest)")
    p.set_defaults(func=_cmd_robustness)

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
    p.set_defaults(func=_cmd_validate_cycles)

    p = sub.add_parser("run-main", help="the main job: the Section V.B validation")
    p.add_argument("--manifest", default="experiments/validate_base.toml")
    p.add_argument("--out", default="results")
    p.add_argument("--until", type=float, default=None)
    p.add_argument("--variants", default="experiments/validation",
                   help="folder of variant manifests run beside it (ablation, tolerance "
                        "reruns, a second design); '' for none")
    p.set_defaults(func=_cmd_run_main)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (*USER_ERRORS, OutputError, ExecutionError) as exc:
        print(f"ccdmpc: error: {exc}", file=sys.stderr)
        return 1 if isinstance(exc, ExecutionError) else 2
    except KeyboardInterrupt:
        print("ccdmpc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
