"""The MPC backends: one formulation of Eqs. (11)-(12), several ways to pose and solve it.

``MPCSettings.backend`` names the backend; :func:`make_controller` builds it. A backend is
a callable ``(model, spec, settings, prediction_algebraic) -> controller`` whose result
follows :class:`Controller`. Built in:

``"condensed"``
    :class:`ccdmpc.mpc.exact_hold.ExactHoldMPC`: the exact-hold prediction condensed onto
    the free inputs, one persistent Clarabel solver (the default for ``"exact_hold"``).
``"sparse"``
    :class:`ccdmpc.mpc.problem.CentralizedMPC`: Eq. (11) literally, states as variables,
    for forward and backward Euler (their default).

The test oracles (``tests/oracles``) register themselves the same way in the tests that
use them.

Adding a backend: write its class in its own module and add one line to :data:`BACKENDS`
(or call :func:`register_backend` from outside the package). Entries are
``"module:attribute"`` strings so that naming a backend imports nothing heavy.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Protocol

import numpy as np

ALL_DISCRETIZATIONS = ("forward_euler", "backward_euler", "exact_hold")

#: name -> (factory or "module:attribute", the discretizations it supports)
BACKENDS: dict[str, tuple[str | Callable, tuple[str, ...]]] = {
    "condensed": ("ccdmpc.mpc.exact_hold:ExactHoldMPC", ("exact_hold",)),
    "sparse": ("ccdmpc.mpc.problem:CentralizedMPC", ("forward_euler", "backward_euler")),
}

#: The backend ``backend = "auto"`` means, per discretization.
DEFAULT_BACKEND = {"exact_hold": "condensed", "forward_euler": "sparse",
                   "backward_euler": "sparse"}


class Controller(Protocol):
    """What the closed loop needs of a backend.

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
        """One call: an :class:`ccdmpc.mpc.problem.MPCPlan` (see
        :meth:`ccdmpc.mpc.problem.CentralizedMPC.solve`)."""


def register_backend(name: str, factory: str | Callable,
                     discretizations: tuple[str, ...] = ("exact_hold",)) -> None:
    """Register ``factory`` as backend ``name`` (replacing one of that name)."""
    unknown = set(discretizations) - set(ALL_DISCRETIZATIONS)
    if unknown:
        raise ValueError(f"unknown discretizations {sorted(unknown)}; choices: "
                         f"{ALL_DISCRETIZATIONS}")
    BACKENDS[name] = (factory, tuple(discretizations))


def check_backend(name: str, discretization: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a backend for ``discretization``."""
    if name not in BACKENDS:
        raise ValueError(f"backend must be 'auto' or one of {tuple(BACKENDS)}, got {name!r}")
    supported = BACKENDS[name][1]
    if discretization not in supported:
        raise ValueError(f"backend {name!r} supports discretization {supported}, not "
                         f"{discretization!r}")


def make_controller(model, spec, settings, prediction_algebraic: np.ndarray) -> Controller:
    """The controller ``settings.backend`` names (``settings.backend_name`` resolved)."""
    name = settings.backend_name
    check_backend(name, settings.discretization)
    factory = BACKENDS[name][0]
    if isinstance(factory, str):
        module, attribute = factory.split(":")
        factory = getattr(import_module(module), attribute)
    return factory(model, spec, settings, prediction_algebraic)
