"""Plant numerics: the compiled residual pass, the LAPACK-direct BDF, the residual scale,
and the optional singular-perturbation reduction of the plant.

:mod:`ccdmpc.model.quasi_steady` zeroes the capacitances of states that carry the
microsecond modes; these tests check what it promises: only constant-parameter states are
chosen, the slower spectrum is kept within 1 %, the reduced model stays a consistent DAE,
and a short hold agrees with the full plant.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from ccdmpc.integrate.plant import Plant, PlantSettings
from ccdmpc.model.quasi_steady import (
    choose_quasi_steady,
    constant_parameter_vertices,
    reduced_state_matrix,
)
from tests.conftest import hev_start

LIMIT_S = 1e-3


@pytest.fixture(scope="module")
def operating_point():
    model, u, xs, x = hev_start()
    return model, x, u, xs


@pytest.fixture(scope="module")
def chosen(operating_point):
    model, x, u, xs = operating_point
    return choose_quasi_steady(model, x, u, xs, LIMIT_S)


def test_only_constant_parameter_dynamic_states_are_chosen(operating_point, chosen):
    model = operating_point[0]
    assert chosen.size > 0
    allowed = constant_parameter_vertices(model)
    assert allowed[chosen].all()
    assert not model.algebraic[chosen].any()
    names = {model.state_names[i] for i in chosen}
    assert "inverter.low_side_voltage" in names
    assert not any("angular_velocity" in n or "state_of_charge" in n for n in names)


def test_slower_spectrum_is_kept_within_one_percent(operating_point, chosen):
    model, x, u, xs = operating_point
    reduced = model.with_quasi_steady(chosen)
    full_values = sla.eigvals(reduced_state_matrix(model, x, u, xs, model.algebraic)[0])
    red_values = sla.eigvals(reduced_state_matrix(model, x, u, xs, reduced.algebraic)[0])
    slow_full = np.sort_complex(full_values[np.abs(full_values) <= 1 / LIMIT_S])
    slow_red = np.sort_complex(red_values[np.abs(red_values) <= 1 / LIMIT_S])
    assert slow_full.size == slow_red.size
    assert np.all(np.abs(slow_full - slow_red) <= 1e-2 * np.maximum(np.abs(slow_full), 1e-6)
                  + 1e-9)
    # exactly the chosen number of fast modes went away
    assert red_values.size == full_values.size - chosen.size


def test_reduced_model_is_a_consistent_dae(operating_point, chosen):
    model, x, u, xs = operating_point
    reduced = model.with_quasi_steady(chosen)
    assert reduced.dynamic_index.size == model.dynamic_index.size - chosen.size
    xr = reduced.consistent(x, u, xs)
    f = reduced.residual(xr, u, xs)
    _, scale = reduced._residual_with_scale(xr, u, xs)
    alg = reduced.algebraic_index
    assert np.all(np.abs(f[alg]) <= 1e-9 * scale[alg] + 1e-12)
    # near rest, the quasi-steady voltages sit close to the full model's initial values
    np.testing.assert_allclose(xr[chosen], x[chosen], rtol=2e-2, atol=1e-6)


def test_a_hold_with_the_reduced_plant_matches_the_full_plant(operating_point):
    model, x, u, xs = operating_point
    u = u.copy()
    u[model.input_names.index("inverter_duty")] = min(
        model.input_upper[model.input_names.index("inverter_duty")],
        u[model.input_names.index("inverter_duty")] + 0.05)
    full = Plant(model, PlantSettings(rtol=1e-7, atol=1e-7, quasi_steady_below_s=None))
    reduced = Plant.at_operating_point(model, PlantSettings(rtol=1e-7, atol=1e-7,
                                                            quasi_steady_below_s=LIMIT_S),
                                       x, u, xs)
    assert reduced.model.quasi_steady.any()
    a = full.hold(0.0, 1.0, x, u)
    b = reduced.hold(0.0, 1.0, x, u)
    assert a.success and b.success
    wheel = model.state_names.index("wheels.wheel_angular_velocity")
    soc = model.state_names.index("battery.state_of_charge")
    assert abs(a.x[wheel] - b.x[wheel]) <= 1e-3 * max(1.0, abs(a.x[wheel]))
    assert abs(a.x[soc] - b.x[soc]) <= 1e-6
    assert b.n_rhs < a.n_rhs


def test_bad_quasi_steady_requests_are_refused(operating_point):
    model = operating_point[0]
    with pytest.raises(ValueError, match="not a dynamic state"):
        model.with_quasi_steady([int(model.algebraic_index[0])])
    with pytest.raises(ValueError, match="quasi_steady_below_s"):
        PlantSettings(quasi_steady_below_s=0.0)
    with pytest.raises(ValueError, match="rtol"):
        PlantSettings(rtol=-1.0)
    with pytest.raises(ValueError, match="fastest_time_constant_s"):
        choose_quasi_steady(model, *operating_point[1:], 0.0)


def test_compiled_residual_pass_matches_numpy_oracle_and_vectorized_path(operating_point, rng):
    from ccdmpc.model.contributions import residual_and_scale_reference

    model, x, u, xs = operating_point
    for _ in range(5):
        xr = x + rng.normal(size=x.size) * (1.0 + np.abs(x)) * 0.1
        ur = np.clip(u + rng.normal(size=u.size) * 0.1, model.input_lower, model.input_upper)
        f, scale = model._residual_with_scale(xr, ur, xs)
        z = np.concatenate([xr, xs])
        alpha, _ = model._alphas(z, ur, gradients=False)
        c = model.packed.contributions
        f_ref, scale_ref = residual_and_scale_reference(
            z, ur, alpha * model.psi, c.rows, c.edges, c.tails, c.heads, c.inputs, c.signs,
            c.coef, model.n_states)
        np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(scale, scale_ref, rtol=1e-12, atol=1e-9)
        # the vectorized three-mode kernel (used for Jacobians) gives the same residual
        f_vec = model._evaluate(xr, ur, xs, jacobian=False)[0]
        np.testing.assert_allclose(f, f_vec, rtol=1e-10, atol=1e-8 * np.abs(scale).max())
        assert np.all(scale >= np.abs(f) * (1 - 1e-12))


def test_lapack_bdf_takes_the_same_steps_as_scipy_bdf(operating_point):
    from scipy.integrate import solve_ivp

    from ccdmpc.integrate.bdf import LapackBDF

    model, x, u, xs = operating_point
    u = u.copy()
    u[model.input_names.index("inverter_duty")] += 0.05
    dyn = model.dynamic_index
    runs = [solve_ivp(lambda t, y: model.dynamic_derivative(y, u, xs), (0.0, 0.5), x[dyn],
                      method=method, jac=lambda t, y: model.dynamic_jacobian(y, u, xs),
                      rtol=1e-5, atol=1e-5) for method in ("BDF", LapackBDF)]
    assert runs[0].success and runs[1].success
    assert runs[0].t.size == runs[1].t.size and runs[0].nlu == runs[1].nlu
    np.testing.assert_allclose(runs[1].y, runs[0].y, rtol=1e-10, atol=1e-10)
