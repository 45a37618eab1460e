"""Immutable run records, their files (JSON / CSV) and figures."""

from ccdmpc.results.record import ClosedLoopResult

__all__ = ["ClosedLoopResult"]
