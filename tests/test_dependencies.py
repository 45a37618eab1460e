"""The checks of scipy's and cvxpy's private parts (ccdmpc/dependencies.py): they pass on
the tested versions and fail the import, in one line naming the package, its installed
version and the tested range, when a name the fork relies on is missing, has other
parameters, is no longer set by its ``__init__`` or (a constant) has another value.

The libraries are changed in place with ``monkeypatch``, never reinstalled.
"""

from __future__ import annotations

import importlib
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

from ccdmpc import dependencies
from ccdmpc.dependencies import TESTED, DependencyError, check_cvxpy_clarabel_path, check_scipy_bdf

ROOT = Path(__file__).resolve().parents[1]
BDF = "scipy.integrate._ivp.bdf"
COMMON = "scipy.integrate._ivp.common"
REDUCED = "cvxpy.reductions.utilities"
CONIF = "cvxpy.reductions.solvers.conic_solvers.clarabel_conif"
STUFFING = "cvxpy.reductions.dcp2cone.cone_matrix_stuffing"


def _three_args(order, factor, extra):
    return order


def _sets_nothing(self, *args, **kwargs):
    self.other = None


def _patch(monkeypatch, module: str, name: str, value) -> None:
    """Set ``module.name`` (``name`` dotted for a class member) or, ``value`` None, delete it."""
    target = importlib.import_module(module)
    *owners, attribute = name.split(".")
    for owner in owners:
        target = getattr(target, owner)
    if value is None:
        monkeypatch.delattr(target, attribute)
    else:
        monkeypatch.setattr(target, attribute, value)


#: (package, module, name, replacement (None: removed), what the message says).
CHANGES = [
    ("scipy", BDF, "NEWTON_MAXITER", 5, f"{BDF}.NEWTON_MAXITER is 5, not 4"),
    ("scipy", BDF, "MAX_ORDER", 6, f"{BDF}.MAX_ORDER is 6, not 5"),
    ("scipy", COMMON, "select_initial_step", None, f"{COMMON}.select_initial_step is missing"),
    ("scipy", BDF, "compute_R", _three_args,
     f"{BDF}.compute_R takes ('order', 'factor', 'extra'), not ('order', 'factor')"),
    ("scipy", BDF, "BDF.__init__", _sets_nothing, f"{BDF}.BDF.__init__ no longer sets self."),
    ("cvxpy", CONIF, "dims_to_solver_cones", None, f"{CONIF}.dims_to_solver_cones is missing"),
    ("cvxpy", REDUCED, "ReducedMat.cache", _three_args, f"{REDUCED}.ReducedMat.cache takes"),
    ("cvxpy", STUFFING, "ParamConeProg.__init__", _sets_nothing,
     f"{STUFFING}.ParamConeProg.__init__ no longer sets self.q"),
]
CHECKS = {"scipy": check_scipy_bdf, "cvxpy": check_cvxpy_clarabel_path}
#: The module that checks at import, and the package it checks.
GUARDED = {"scipy": "ccdmpc.integrate.scipy_bdf_fork", "cvxpy": "ccdmpc.mpc.clarabel_path"}


def test_the_installed_versions_pass():
    check_scipy_bdf()
    check_cvxpy_clarabel_path()


def test_the_tested_ranges_are_those_of_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    ranges = {r.name: str(r.specifier) for r in map(Requirement, project["dependencies"])}
    for package, tested in TESTED.items():
        assert Requirement(package + tested).specifier == Requirement(
            package + ranges[package]).specifier, package


@pytest.mark.parametrize("package, module, name, value, says", CHANGES,
                         ids=[f"{c[0]}-{c[2]}" for c in CHANGES])
def test_a_changed_private_part_is_one_line_naming_version_and_range(
        monkeypatch, package, module, name, value, says):
    _patch(monkeypatch, module, name, value)
    with pytest.raises(DependencyError) as info:
        CHECKS[package]()
    message = str(info.value)
    assert "\n" not in message
    assert says in message
    assert f"installed {package} {metadata.version(package)} differs" in message
    assert f"tested range {package}{TESTED[package]}" in message
    assert isinstance(info.value, ImportError)


def test_the_message_names_the_installed_version(monkeypatch):
    monkeypatch.setattr(dependencies.metadata, "version", lambda package: "1.18.0")
    _patch(monkeypatch, BDF, "MIN_FACTOR", 0.25)
    with pytest.raises(DependencyError, match=r"the installed scipy 1\.18\.0 differs: "
                                              r"scipy\.integrate\._ivp\.bdf\.MIN_FACTOR is "
                                              r"0\.25, not 0\.2"):
        check_scipy_bdf()


@pytest.mark.parametrize("package", sorted(GUARDED))
def test_the_guarded_module_fails_at_import(monkeypatch, package):
    """Importing the fork (or clarabel_path.py) anew with a changed library raises, before any of
    its private imports."""
    module = GUARDED[package]
    importlib.import_module(module)  # imported as it is, to be restored afterwards
    monkeypatch.delitem(sys.modules, module)
    changed = next(c for c in CHANGES if c[0] == package)
    _patch(monkeypatch, changed[1], changed[2], changed[3])
    with pytest.raises(DependencyError, match=f"{module} relies on private parts of {package}"):
        importlib.import_module(module)
