"""The commands of ``ccdmpc``: one function per subcommand, each taking the parsed
arguments and returning the exit code (:mod:`ccdmpc.cli.parser` declares the arguments).
"""

from __future__ import annotations

import os
from pathlib import Path

from ccdmpc.study.reader import ROLES, StoreReader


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


def cmd_model(args) -> int:
    """``ccdmpc model``."""
    from ccdmpc.results.describe import describe_model

    print(describe_model(args.problem, picture=args.picture))
    return 0


def cmd_simulate(args) -> int:
    """``ccdmpc simulate``."""
    from ccdmpc.study.simulate import simulate_manifest

    out = ensure_writable(args.out) if args.out else None
    simulate_manifest(args.manifest, out=out, cycle=args.cycle, until_s=args.until,
                      progress=not args.quiet)
    return 0


def cmd_run_main(args) -> int:
    """``ccdmpc run-main``."""
    from ccdmpc.results.validation_report import write_validation_report
    from ccdmpc.study.validation import run_validation

    done = run_validation(Path(args.manifest), Path(args.out), until_s=args.until,
                          variants=Path(args.variants) if args.variants else None)
    write_validation_report(Path(args.out), done.metrics, Path(args.manifest), runs=done.runs)
    return 0


def cmd_optimize(args) -> int:
    """``ccdmpc optimize``."""
    from ccdmpc.study.optimize import run_study

    _check_workers(args.workers)
    run_study(args.manifest, resume=args.resume, workers=args.workers, store_path=args.store,
              progress=not args.quiet)
    return 0


def cmd_report(args) -> int:
    """``ccdmpc report``."""
    from ccdmpc.results.study_report import write_study_report

    ensure_writable(Path(args.out).parent)
    print(f"wrote {write_study_report(args.store, args.study, args.out)}")
    return 0


def cmd_tables(args) -> int:
    """``ccdmpc tables``."""
    from ccdmpc.results.tables import write_tables

    StoreReader(args.store).close()  # a missing or foreign store: nothing written
    out = ensure_writable(args.out)
    causes = Path(args.causes) if args.causes else out / "causes.toml"
    written = write_tables(args.store, out, names=_study_names(args), causes=causes)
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


def cmd_explore(args) -> int:
    """``ccdmpc explore``."""
    from ccdmpc.results import explore

    front = explore.load_front(args.store, args.study, args.pool or ())  # inputs checked first
    choice = explore.compromise(front, explore.parse_weights(args.weights, front),
                                explore.parse_m(args.m))
    plan = None
    if args.resimulate is not None:
        from ccdmpc.study.resimulate import prepare

        index = choice["index"] if args.resimulate == "compromise" else args.resimulate
        plan = prepare(front.study, front.record["manifest_path"], front.rows,
                       front.objectives, index)
    out = ensure_writable(args.out or Path("results") / "explore" / args.study)
    print(explore.summary(front, choice))
    for path in explore.write_explore(front, choice, out):
        print(f"wrote {path}")
    if plan is not None:
        from ccdmpc.study.resimulate import run

        for path in run(plan, out):
            print(f"wrote {path}")
    return 0


def cmd_status(args) -> int:
    """``ccdmpc status``."""
    from ccdmpc.study.status import status_report

    print(status_report(args.store, args.study))
    return 0


def cmd_export_store(args) -> int:
    """``ccdmpc export-store``."""
    from ccdmpc.study.store_export import export_store, summary_line

    print(summary_line(export_store(args.store, args.out), args.store, args.out))
    return 0


def cmd_import_store(args) -> int:
    """``ccdmpc import-store``."""
    from ccdmpc.study.store_export import import_store

    counts = import_store(args.export, args.store, replace=args.replace)
    print(f"wrote {args.store} from {args.export}: "
          + ", ".join(f"{table} {n}" for table, n in counts.items()))
    return 0


def cmd_prune_store(args) -> int:
    """``ccdmpc prune-store``."""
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


def cmd_reruns(args) -> int:
    """``ccdmpc reruns``."""
    from ccdmpc.study.reruns import TOLERANCES, describe, plan_reruns, run_reruns

    plan = plan_reruns(args.store, _study_names(args), _run_arguments(args, TOLERANCES))
    print("\n".join(describe(plan)))
    if not args.dry_run:
        print(f"ran {run_reruns(plan, workers=args.workers)} reruns")
    if args.no_figures:
        return 0
    from ccdmpc.study import figure_runs

    figures = figure_runs.plan_figure_runs(args.store, _study_names(args))
    print("\n".join(figure_runs.describe_figure_runs(figures)))
    if not args.dry_run:
        print(f"ran {figure_runs.run_figure_runs(figures)} figure re-simulations")
    return 0


def cmd_cross_evaluate(args) -> int:
    """``ccdmpc cross-evaluate``."""
    from ccdmpc.study import cross_evaluation as cross

    plan = cross.plan_cross_evaluation(args.store, args.studies or cross.STUDIES, args.cycles,
                                       _run_arguments(args, cross.TOLERANCES))
    print("\n".join(cross.describe(plan)))
    if not args.dry_run:
        cross.run_cross_evaluation(plan, workers=args.workers)
    return 0


def _study_names(args) -> dict:
    return {role: getattr(args, role, None) for role in (*ROLES, "robust")}


def cmd_robustness(args) -> int:
    """``ccdmpc robustness``."""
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


def cmd_validate_cycles(args) -> int:
    """``ccdmpc validate-cycles``."""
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
