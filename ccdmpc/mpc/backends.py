"""The MPC's QP paths: one formulation of Eqs. (11)-(12), the ways to transcribe and solve it.

A *QP path* is a transcription of the formulation
(:class:`ccdmpc.mpc.formulation.Formulation`) with its solve path. The manifest key
``[controller] backend`` (``MPCSettings.backend``, a hashed settings field, hence its name)
selects one; it is unrelated to a study's executor backend (``[run] backend``).
:func:`make_controller` builds it. A QP path is a callable
``(model, spec, settings, prediction_algebraic) -> controller`` whose result follows
:class:`Controller`. Built in:

``"condensed"``
    :class:`ccdmpc.mpc.exact_hold.ExactHoldMPC`: the exact-hold prediction condensed onto
    the free inputs, one persistent Clarabel solver (the default for ``"exact_hold"``).
``"sparse"``
    :class:`ccdmpc.mpc.sparse_qp.CentralizedMPC`: Eq. (11) literally, states as variables,
    solved by cvxpy, for forward and backward Euler (their default).

The test oracles (``tests/oracles``) are registered the same way by the tests that use
them.

Adding a QP path: write its class in its own module and add one line to :data:`QP_PATHS`
(or call :func:`register_qp_path` from outside the package). Entries are
``"module:attribute"`` strings so that naming a QP path imports nothing heavy.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Protocol

import numpy as np

ALL_DISCRETIZATIONS = ("forward_euler", "backward_euler", "exact_hold")

#: name -> (factory or "module:attribute", the discretizations it supports)
QP_PATHS: dict[str, tuple[str | Callable, tuple[str, ...]]] = {
    "condensed": ("ccdmpc.mpc.exact_hold:ExactHoldMPC", ("exact_hold",)),
    "sparse": ("ccdmpc.mpc.sparse_qp:CentralizedMPC", ("forward_euler", "backward_euler")),
}

#: The QP path ``backend = "auto"`` means, per discretization.
DEFAULT_QP_PATH = {"exact_hold": "condensed", "forward_euler": "sparse",
                   "backward_euler": "sparse"}


class Controller(Protocol):
    """What the closed loop needs of a controller.

    Attributes
    ----------
    prediction_algebraic : ndarray of bool
        The prediction model's algebraic states.
    hold_stage_offset : int
        Plan stage whose algebraic states hold over step ``j`` is ``j + offset``.
    compile_count, retries : int
        Problem declarations so far and accepted retries of failed solves.
    """

    prediction_algebraic: np.ndarray
    hold_stage_offset: int
    compile_count: int
    retries: int

    def solve(self, lin, x_now, u_last, reference, sinks):
        """One call: an :class:`ccdmpc.mpc.plan.MPCPlan` (see
        :meth:`ccdmpc.mpc.sparse_qp.CentralizedMPC.solve`)."""


def register_qp_path(name: str, factory: str | Callable,
                     discretizations: tuple[str, ...] = ("exact_hold",)) -> None:
    """Register ``factory`` as QP path ``name`` (replacing one of that name); a manifest
    then selects it as ``backend = name``."""
    unknown = set(discretizations) - set(ALL_DISCRETIZATIONS)
    if unknown:
        raise ValueError(f"unknown discretizations {sorted(unknown)}; choices: "
                         f"{ALL_DISCRETIZATIONS}")
    QP_PATHS[name] = (factory, tuple(discretizations))


def check_qp_path(name: str, discretization: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a QP path for ``discretization``."""
    if name not in QP_PATHS:
        raise ValueError(f"backend must be 'auto' or one of {tuple(QP_PATHS)}, got {name!r}")
    supported = QP_PATHS[name][1]
    if discretization not in supported:
        raise ValueError(f"backend {name!r} supports discretization {supported}, not "
                         f"{discretization!r}")


def make_controller(model, spec, settings, prediction_algebraic: np.ndarray) -> Controller:
    """The controller ``settings.backend`` names (``settings.qp_path`` resolved)."""
    name = settings.qp_path
    check_qp_path(name, settings.discretization)
    factory = QP_PATHS[name][0]
    if isinstance(factory, str):
        module, attribute = factory.split(":")
        factory = getattr(import_module(module), attribute)
    return factory(model, spec, settings, prediction_algebraic)
