"""Numeric graph-based models: flows, residuals, algebraic solves, Jacobians, and the
right-hand side a plant integrates, compiled (the plant: :mod:`ccdmpc.integrate`)."""

from ccdmpc.model.build import build_model
from ccdmpc.model.graph_model import GraphModel, ModelEvaluation

__all__ = ["GraphModel", "ModelEvaluation", "build_model"]
