"""Linearization of a graph-based model in the form of Eq. (10)."""

from ccdmpc.linearization.linearize import LinearModel, linearize

__all__ = ["LinearModel", "linearize"]
