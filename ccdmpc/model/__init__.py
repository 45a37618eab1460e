"""Numeric graph-based models: flows, residuals, algebraic solves, Jacobians, the plant."""

from ccdmpc.model.graph_model import GraphModel, ModelEvaluation

__all__ = ["GraphModel", "ModelEvaluation"]
