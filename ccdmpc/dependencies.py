"""The versions of scipy and cvxpy ccdmpc is tested with, and checks of their private parts
that ccdmpc uses.

Two modules go past a library's public API:

* :mod:`ccdmpc.integrate.scipy_bdf_fork` (scipy's BDF step, compiled) imports the constants of
  ``scipy.integrate._ivp.bdf`` and ``EPS`` and ``select_initial_step`` of
  ``scipy.integrate._ivp.common``, and mirrors ``BDF.__init__``, ``BDF._step_impl``,
  ``solve_bdf_system``, ``compute_R``, ``change_D`` and ``BdfDenseOutput``;
* :mod:`ccdmpc.mpc.clarabel_path` (the MPC's Clarabel path) reads cvxpy's compiled
  parameter-to-data map: ``ParamConeProg``'s data, ``ReducedMat``'s ``cache``,
  ``reduced_mat``, ``problem_data_index`` and ``get_matrix_from_tensor``, ``CONSTANT_ID``
  and the Clarabel interface's ``dims_to_solver_cones``.

Each calls its check (:func:`check_scipy_bdf`, :func:`check_cvxpy_clarabel_path`) before it
imports them. A name that is missing, has other parameters, is no longer set by the ``__init__``
that used to set it or (a constant) has another value fails the import with one line
naming the package, its installed version and the tested range (:data:`TESTED`, the
ranges of ``pyproject.toml``).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import textwrap
from dataclasses import dataclass
from importlib import metadata

#: The tested version ranges of the packages whose private parts ccdmpc uses (the same as
#: in ``pyproject.toml``; ``requirements.lock`` has the exact tested versions).
TESTED = {"scipy": ">=1.17.1,<1.18", "cvxpy": ">=1.9.3,<1.10"}

_ANY = object()


class DependencyError(ImportError):
    """An installed package's private parts are not those ccdmpc was written against."""


@dataclass(frozen=True)
class Expected:
    """One private name a module of ccdmpc relies on.

    Attributes
    ----------
    module : str
        Where it is (``scipy.integrate._ivp.bdf``).
    name : str
        Its name there, dotted for a class member (``BDF._step_impl``).
    value : object
        The value of a constant (unset: any value).
    parameters : tuple of str, optional
        The parameter names of a function, in order (None: not checked).
    assigns : tuple of str
        Attributes a method (an ``__init__``) sets on ``self``.
    """

    module: str
    name: str
    value: object = _ANY
    parameters: tuple[str, ...] | None = None
    assigns: tuple[str, ...] = ()


_BDF, _COMMON = "scipy.integrate._ivp.bdf", "scipy.integrate._ivp.common"
#: What :mod:`ccdmpc.integrate.scipy_bdf_fork` relies on.
SCIPY_BDF = (
    Expected(_BDF, "MAX_ORDER", 5),
    Expected(_BDF, "NEWTON_MAXITER", 4),
    Expected(_BDF, "MIN_FACTOR", 0.2),
    Expected(_BDF, "MAX_FACTOR", 10),
    Expected(_BDF, "compute_R", parameters=("order", "factor")),
    Expected(_BDF, "change_D", parameters=("D", "order", "factor")),
    Expected(_BDF, "solve_bdf_system", parameters=(
        "fun", "t_new", "y_predict", "c", "psi", "LU", "solve_lu", "scale", "tol")),
    Expected(_BDF, "BDF._step_impl", parameters=("self",)),
    Expected(_BDF, "BDF.__init__", assigns=(
        "h_abs", "newton_tol", "J", "lu", "solve_lu", "gamma", "alpha", "error_const", "D",
        "order", "n_equal_steps")),
    Expected(_BDF, "BdfDenseOutput.__init__",
             parameters=("self", "t_old", "t", "h", "order", "D")),
    Expected(_COMMON, "EPS", 2.220446049250313e-16),
    Expected(_COMMON, "select_initial_step", parameters=(
        "fun", "t0", "y0", "t_bound", "max_step", "f0", "direction", "order", "rtol", "atol")),
)
_REDUCED = "cvxpy.reductions.utilities"
#: What :mod:`ccdmpc.mpc.clarabel_path` relies on.
CVXPY_CLARABEL_PATH = (
    Expected("cvxpy.lin_ops.lin_op", "CONSTANT_ID"),
    Expected("cvxpy.reductions.solvers.conic_solvers.clarabel_conif", "dims_to_solver_cones",
             parameters=("cone_dims",)),
    Expected(_REDUCED, "ReducedMat.__init__", assigns=("matrix_data", "reduced_mat",
                                                        "problem_data_index")),
    Expected(_REDUCED, "ReducedMat.cache", parameters=("self", "keep_zeros"),
             assigns=("reduced_mat", "problem_data_index")),
    Expected(_REDUCED, "ReducedMat.get_matrix_from_tensor",
             parameters=("self", "param_vec", "with_offset")),
    Expected("cvxpy.reductions.dcp2cone.cone_matrix_stuffing", "ParamConeProg.__init__",
             assigns=("q", "x", "reduced_A", "reduced_P", "param_id_to_col",
                      "total_param_size", "var_id_to_col")),
)


def installed_version(package: str) -> str:
    """The installed version of ``package`` ("unknown" without distribution metadata)."""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "unknown"


def _self_assignments(function) -> set[str]:
    """Attributes ``function`` assigns to ``self`` (read from its source)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
    names = set()
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                and isinstance(node.value, ast.Name) and node.value.id == "self"):
            names.add(node.attr)
    return names


def difference(expected: Expected) -> str | None:
    """How the installed library differs from ``expected`` (None: it does not)."""
    where = f"{expected.module}.{expected.name}"
    try:
        obj = importlib.import_module(expected.module)
        for part in expected.name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        return f"{where} is missing"
    if expected.value is not _ANY and not obj == expected.value:
        return f"{where} is {obj!r}, not {expected.value!r}"
    if expected.parameters is not None:
        try:
            found = tuple(inspect.signature(obj).parameters)
        except (TypeError, ValueError):
            found = None
        if found != expected.parameters:
            return f"{where} takes {found}, not {expected.parameters}"
    if expected.assigns:
        try:
            assigned = _self_assignments(obj)
        except (OSError, TypeError, SyntaxError):
            return f"{where} has no readable source"
        missing = [a for a in expected.assigns if a not in assigned]
        if missing:
            return f"{where} no longer sets self.{missing[0]}"
    return None


def check(package: str, user: str, expected: tuple[Expected, ...]) -> None:
    """Raise :class:`DependencyError` (one line) if any of ``expected`` differs.

    Parameters
    ----------
    package : str
        The distribution (``"scipy"``), a key of :data:`TESTED`.
    user : str
        The ccdmpc module that relies on them, for the message.
    expected : tuple of Expected
    """
    for item in expected:
        problem = difference(item)
        if problem:
            raise DependencyError(
                f"{user} relies on private parts of {package} (tested range "
                f"{package}{TESTED[package]}), but the installed {package} "
                f"{installed_version(package)} differs: {problem}; install the tested "
                "versions: pip install -r requirements.lock")


def check_scipy_bdf() -> None:
    """The check of :mod:`ccdmpc.integrate.scipy_bdf_fork` (:data:`SCIPY_BDF`)."""
    check("scipy", "ccdmpc.integrate.scipy_bdf_fork", SCIPY_BDF)


def check_cvxpy_clarabel_path() -> None:
    """The check of :mod:`ccdmpc.mpc.clarabel_path` (:data:`CVXPY_CLARABEL_PATH`)."""
    check("cvxpy", "ccdmpc.mpc.clarabel_path", CVXPY_CLARABEL_PATH)
