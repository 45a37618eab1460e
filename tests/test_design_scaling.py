"""Design augmentation, Eq. (3): Psi_c and Psi from declared scalings, without rebuilding."""

import numpy as np
import pytest

from ccdmpc.model import build_model
from ccdmpc_problems.toys import battery_bus, thermal_loop


def test_thermal_loop_design_scales_only_named_elements(rng):
    nominal = build_model(thermal_loop.build_system())
    model = nominal.with_design({"radiator_size": 4.0})
    np.testing.assert_array_equal(nominal.psi, np.ones(model.n_edges))  # left as it was
    radiator_edge = model.edge_names.index("loop.e4")
    cold = model.state_names.index("loop.cold_side_temperature")
    expected_psi = np.ones(model.n_edges)
    expected_psi[radiator_edge] = 4.0
    expected_psi_c = np.ones(model.n_states)
    expected_psi_c[cold] = 0.5 * 4.0
    np.testing.assert_array_equal(model.psi, expected_psi)
    np.testing.assert_array_equal(model.psi_c, expected_psi_c)
    x = rng.uniform(20, 80, 3)
    y = model.edge_flows(x, np.array([0.1]), np.array([500.0, 25.0]))
    assert y[radiator_edge] == pytest.approx(4.0 * 30.0 * (x[2] - 25.0))


def test_battery_design_inverse_and_affine_factors():
    model = build_model(battery_bus.build_system(), design={"parallel_strings": 2.5})
    soc = model.state_names.index("battery.state_of_charge")
    temp = model.state_names.index("battery.temperature")
    loss = model.edge_names.index("battery.e3")
    assert model.psi_c[soc] == 2.5
    assert model.psi_c[temp] == 2.5
    assert model.psi[loss] == pytest.approx(1 / 2.5)
    c, _ = model.capacitances(model.initial_state)
    assert c[soc] == pytest.approx(2.5 * battery_bus.CHARGE_C * battery_bus.ocv(0.8))


def test_unknown_design_variable_is_an_error():
    model = build_model(thermal_loop.build_system())
    with pytest.raises(KeyError, match="unknown design variable 'radiator'"):
        model.with_design({"radiator": 2.0})


def test_toys_cover_every_vertex_and_edge_type():
    models = [build_model(thermal_loop.build_system()), build_model(battery_bus.build_system())]
    vertex_types = set().union(*(set(m.vertex_types) for m in models))
    edge_types = set().union(*(set(m.edge_types) for m in models))
    assert vertex_types == {1, 2, 3}
    assert edge_types >= {1, 2, 3, 4, 5, 6, 7, 8}
