"""Command line: ``ccdmpc model``, ``simulate``, ``optimize``, ``status``, ``tables``, ...

Bad input (manifest, cycle, problem, output folder) ends with one line on stderr naming
the file, the field and what was expected, and exit code 2 - never a traceback.
"""

from __future__ import annotations

import sys

from ccdmpc.cli.commands import OutputError
from ccdmpc.cli.parser import build_parser
from ccdmpc.closedloop.cycle import CycleError
from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.problem import ProblemError
from ccdmpc.results.explore import ExploreError
from ccdmpc.results.studies_report import CausesError
from ccdmpc.study.cross_evaluation import CrossEvaluationError
from ccdmpc.study.executors import ExecutionError
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.resimulate import ResimulationError
from ccdmpc.study.store import StoreError

USER_ERRORS = (ManifestError, CycleError, ProblemError, ModelDeclarationError, StoreError,
               ExploreError, ResimulationError, CrossEvaluationError, CausesError)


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
