"""The compiled nonlinear parameters against the Python functions they are compiled from.

* ``bisect.bisect_right`` in compiled code gives Python's index (ties and ends included);
* a :class:`SmoothTable`'s ``value`` / ``slope`` closures compiled give Python's numbers;
* the HEV's generated parameter function gives the Python parameters bit for bit at states
  scattered around a hold, and a compiled-parameter hold equals a Python-parameter hold;
* the cache key reads values: another table is another file, the same table the same file;
* a parameter numba cannot compile leaves the Python path, says why, and a failure is
  remembered; a compiled function that disagrees with Python is not used.
"""

from __future__ import annotations

import bisect
import math
import types
import warnings

import numba
import numpy as np
import pytest

import ccdmpc.model.hold_functions as hold_functions
import ccdmpc.model.hold_structure as hold_structure
from ccdmpc.graph.nonlinear import SmoothTable
from ccdmpc.integrate.plant import Plant
from ccdmpc.model import build_model
from ccdmpc.model.compiled_parameters import compile_parameters, evaluate_point
from ccdmpc.model.hold_functions import HoldFunctions
from ccdmpc_problems.hev.system import build_system
from tests.conftest import hev_start


@pytest.fixture()
def kernel_cache(tmp_path, monkeypatch):
    """A fresh kernel cache folder for the test."""
    monkeypatch.setenv("CCDMPC_KERNEL_CACHE", str(tmp_path))
    return tmp_path


@pytest.fixture(scope="module")
def hev():
    """``(model, u, xs, x0)``: the HEV at its initial state and perturbed inputs."""
    return hev_start(seed=11)


def test_compiled_bisect_right_gives_pythons_index(rng):
    @numba.njit
    def compiled(a, x):
        return bisect.bisect_right(a, x)

    breaks = tuple(float(v) for v in np.sort(rng.normal(size=9)))
    queries = [*breaks, breaks[0] - 1.0, breaks[-1] + 1.0, *rng.normal(size=50)]
    for x in queries:
        assert compiled(breaks, x) == bisect.bisect_right(breaks, x)
        assert compiled(np.array(breaks), x) == bisect.bisect_right(breaks, x)


def test_a_compiled_table_gives_the_python_tables_numbers(rng):
    x = np.cumsum(rng.uniform(0.1, 1.0, size=12))
    table = SmoothTable(x, np.sin(x))
    value, slope = numba.njit(table.value), numba.njit(table.slope)
    for q in [*x, x[0] - 0.5, x[-1] + 0.5, *rng.uniform(x[0] - 1, x[-1] + 1, size=200)]:
        q = float(q)
        assert value(q) == table(q)
        assert slope(q) == table.derivative(q)


def test_hev_parameters_compile_and_equal_python_bit_for_bit(hev, rng):
    model, u, xs, x0 = hev
    functions = HoldFunctions(model, u)
    s = functions.s
    assert s.parameters_address != 0, s.parameters_reason
    xd0 = x0[model.dynamic_index]
    spread = 0.02 * (np.abs(xd0) + 1.0)
    for _ in range(200):
        xd = xd0 + spread * rng.normal(size=xd0.size)
        functions._parameters(0.0, xd)
        python = functions.P.copy()
        functions.P[: functions.a.size + functions.c.size] = np.nan
        evaluate_point(s.parameters_address, xd, functions.u, functions.z[model.n_states:],
                       functions.a, functions.c, functions.psi_array, functions.psi_c_array)
        # the entries the compiled function does not write are NaN here, so compare those
        # it writes and check that it writes exactly the state-dependent ones
        written = np.flatnonzero(~np.isnan(functions.P))
        expected = {j for j, *_ in s.state_params} | {model.n_edges + i for i, *_ in s.caps}
        assert expected <= set(written.tolist())
        np.testing.assert_array_equal(functions.P[written], python[written])
        functions.P[:] = python


def test_a_compiled_parameter_hold_equals_a_python_parameter_hold(hev, monkeypatch):
    model, u, xs, x0 = hev
    grid = np.linspace(0.0, 1.0, 11)
    compiled = Plant(build_model(build_system(25.0))).hold(0.0, 1.0, x0, u, grid)
    monkeypatch.setattr(hold_structure, "compile_parameters", lambda *a: (0, "off"))
    python_model = build_model(build_system(25.0))
    python = Plant(python_model).hold(0.0, 1.0, x0, u, grid)
    assert python_model.derived("compiled_structure", None).parameters_address == 0
    assert compiled.success and python.success
    np.testing.assert_array_equal(compiled.samples, python.samples)
    assert compiled.n_rhs == python.n_rhs


def _edge_parameters(function):
    """One state-dependent parameter reading dynamic state 0 (``compile_parameters``'
    input layout)."""
    return [(0, function, None, [(1, 0)], [])], []


def _evaluate(address, x):
    a, c = np.zeros(1), np.zeros(0)
    evaluate_point(address, np.array([x]), np.zeros(0), np.zeros(0), a, c, np.ones(1),
                   np.ones(0))
    return a[0]


def test_the_cache_key_reads_the_tables_values(kernel_cache):
    x = np.linspace(0.0, 1.0, 6)
    first, second, again = SmoothTable(x, x ** 2), SmoothTable(x, x ** 3), SmoothTable(x, x ** 2)
    address, reason = compile_parameters(*_edge_parameters(first.value))
    assert address and not reason
    assert _evaluate(address, 0.55) == first(0.55)
    address_2, _ = compile_parameters(*_edge_parameters(second.value))
    assert _evaluate(address_2, 0.55) == second(0.55) != first(0.55)
    compile_parameters(*_edge_parameters(again.value))
    assert len(list(kernel_cache.glob("ccdmpc_parameters_*.py"))) == 2


class _Gain:
    def __init__(self, k: float) -> None:
        self.k = k


_GAIN = _Gain(2.0)


def _reads_an_object(x):
    return _GAIN.k * x


def _not_in_numbas_subset(x):
    if isinstance(x, np.ndarray):
        return x
    return math.sqrt(abs(x))


def test_a_parameter_reading_an_object_stays_python(kernel_cache):
    address, reason = compile_parameters(*_edge_parameters(_reads_an_object))
    assert address == 0 and "_Gain object" in reason
    assert not list(kernel_cache.glob("*.py"))


def test_a_parameter_numba_cannot_type_stays_python_and_is_remembered(kernel_cache):
    address, reason = compile_parameters(*_edge_parameters(_not_in_numbas_subset))
    assert address == 0 and reason.startswith("numba cannot compile them")
    failed = list(kernel_cache.glob("*.failed"))
    assert len(failed) == 1
    assert compile_parameters(*_edge_parameters(_not_in_numbas_subset)) == (0, reason)


def test_compiled_parameters_that_disagree_with_python_are_not_used(hev, monkeypatch):
    model, u, xs, x0 = hev
    fresh = build_model(build_system(25.0))

    def wrong(address, x, u_, s, a, c, psi, psi_c):
        a[:] = 1.0

    monkeypatch.setattr(hold_functions, "evaluate_point", wrong)
    grid = np.linspace(0.0, 0.2, 3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = Plant(fresh).hold(0.0, 0.2, x0, u, grid)
    structure = fresh.derived("compiled_structure", None)
    assert structure.parameters_address == 0
    assert "differ" in structure.parameters_reason
    assert any("differ" in str(w.message) for w in caught)
    monkeypatch.undo()
    reference = Plant(build_model(build_system(25.0))).hold(0.0, 0.2, x0, u, grid)
    np.testing.assert_array_equal(result.samples, reference.samples)


def test_an_unwritable_kernel_cache_keeps_the_python_path(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("CCDMPC_KERNEL_CACHE", str(blocker / "kernels"))
    address, reason = compile_parameters(*_edge_parameters(_not_in_numbas_subset))
    assert address == 0 and "not writable" in reason


_HELPERS = types.ModuleType("ccdmpc_test_helpers")  # a module a parameter reads through


def _double(x):
    return 2.0 * x


def _triple(x):
    return 3.0 * x


def _through_a_module(x):
    return _HELPERS.scale(x)


def _with_a_default(x, k=2.0):
    return k * x


def test_an_edited_module_function_or_default_is_a_new_kernel(kernel_cache, monkeypatch):
    monkeypatch.setattr(_HELPERS, "scale", _double, raising=False)
    address, reason = compile_parameters(*_edge_parameters(_through_a_module))
    assert address and not reason and _evaluate(address, 1.5) == 3.0
    monkeypatch.setattr(_HELPERS, "scale", _triple)
    address, reason = compile_parameters(*_edge_parameters(_through_a_module))
    assert address and _evaluate(address, 1.5) == 4.5
    address, _ = compile_parameters(*_edge_parameters(_with_a_default))
    assert _evaluate(address, 1.5) == 3.0
    monkeypatch.setattr(_with_a_default, "__defaults__", (3.0,))
    address, _ = compile_parameters(*_edge_parameters(_with_a_default))
    assert _evaluate(address, 1.5) == 4.5
    assert len(list(kernel_cache.glob("ccdmpc_parameters_*.py"))) == 4


def test_another_design_of_the_same_system_reuses_the_kernel(hev):
    model, u, xs, x0 = hev
    other = model.with_design({name: 1.3 * value for name, value in model.design.items()})
    first = HoldFunctions(model, u).s.parameters_address
    assert first and HoldFunctions(other, u).s.parameters_address == first


def test_hev_gradients_are_in_numbas_subset_and_equal_python(hev, rng):
    """Every state-dependent HEV parameter's gradient compiles too (the Jacobian may
    compile them next) and gives Python's partials."""
    from ccdmpc.model.compiled_parameters import _fresh

    model, u, xs, x0 = hev
    s = HoldFunctions(model, u).s
    gradients = [(g, len(getters)) for _, _, g, getters, _ in s.state_params]
    gradients += [(g, 1) for _, _, _, g in s.caps]
    for gradient, arity in gradients:
        fresh = _fresh(gradient, {})
        compiled = numba.njit(lambda a: fresh(a)) if arity == 1 else \
            numba.njit(lambda a, b: fresh(a, b))
        for _ in range(20):
            args = tuple(float(v) for v in rng.uniform(-5.0, 500.0, size=arity))
            assert tuple(compiled(*args)) == tuple(gradient(*args))


def test_the_model_description_says_how_the_parameters_run():
    from ccdmpc.results.describe import describe_model

    assert "nonlinear parameters: 9 read a state, compiled into the plant" in \
        describe_model("hev")
    assert "nonlinear parameters: none reads a state" in describe_model("toys.thermal_loop")
