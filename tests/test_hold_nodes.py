"""The audit's quadrature over a hold's nodes (ccdmpc.closedloop.hold_nodes)."""

import numpy as np
import pytest

from ccdmpc.closedloop.hold_nodes import node_weights, select_points


def test_simpson_weights_at_the_middle():
    w = node_weights(np.array([0.0, 0.5, 1.0]), np.array([False, True, False]))
    np.testing.assert_allclose(w, [1 / 6, 4 / 6, 1 / 6], rtol=0, atol=1e-15)


@pytest.mark.parametrize("r", [1 / 3, 0.4, 0.5, 0.61, 2 / 3])
def test_a_panel_integrates_quadratics_exactly_with_nonnegative_weights(r):
    a, b = 0.3, 1.7
    t = np.array([a, a + r * (b - a), b])
    w = node_weights(t, np.array([False, True, False]))
    assert (w >= -1e-15).all()
    for p, exact in ((0, b - a), (1, (b**2 - a**2) / 2), (2, (b**3 - a**3) / 3)):
        assert w @ t**p == pytest.approx(exact, rel=1e-13)


def test_mixed_panels_and_trapezoids():
    # panels [0, 0.4] (middle 0.2) and [0.45, 1] (middle 0.7); trapezoid on [0.4, 0.45]
    t = np.array([0.0, 0.2, 0.4, 0.45, 0.7, 1.0])
    interior = np.array([False, True, False, False, True, False])
    w = node_weights(t, interior)
    f = np.sin(3.0 * t)
    # the same integral assembled by hand: Simpson, trapezoid, quadratic with r = 5/11
    h1, h3 = 0.4, 0.55
    r = 0.25 / 0.55
    hand = h1 / 6 * (f[0] + 4 * f[1] + f[2]) + 0.05 / 2 * (f[2] + f[3]) + h3 * (
        (0.5 - 1 / (6 * r)) * f[3] + f[4] / (6 * r * (1 - r)) + (1 / 3 - r / 2) / (1 - r) * f[5])
    assert w @ f == pytest.approx(hand, rel=1e-14)
    assert w @ f == pytest.approx((1 - np.cos(3.0)) / 3, rel=1e-2)  # coarse panels
    assert w.sum() == pytest.approx(1.0, rel=1e-14)


def test_no_interior_is_the_trapezoid_rule():
    t = np.array([0.0, 0.1, 0.35, 1.0])
    f = t**2 + 1
    w = node_weights(t, np.zeros(4, bool))
    assert w @ f == pytest.approx(np.trapezoid(f, t), rel=1e-14)


def _middle(base, samples):
    """The middle samples select_points picks for nodes ``base`` (its start, then steps)."""
    source, is_node, weights, _, _ = select_points(
        float(base[0]), samples, np.zeros(samples.size, bool), np.asarray(base[1:], float),
        False)
    picked = [samples[k] for k in source[is_node] if 0 <= k < samples.size]
    return np.array(picked), weights


def test_middle_samples_pick_the_nearest_sample_in_the_middle_third():
    base = np.array([0.0, 0.005, 0.1, 0.135, 1.0])
    samples = np.round(np.arange(1, 101) * 0.01, 10)  # 0.01 .. 1.0
    chosen, weights = _middle(base, samples)
    # [0, 0.005]: none inside; [0.005, 0.1]: 0.05 (middle 0.0525 -> 0.05);
    # [0.1, 0.135]: 0.11, 0.12, 0.13 at r = 0.29, 0.57, 0.86 -> 0.12;
    # [0.135, 1.0]: middle 0.5675 -> 0.57 (1.0 is the last step: a node, not a sample)
    np.testing.assert_allclose(chosen, [0.05, 0.12, 0.57], atol=1e-12)
    nodes = np.array([0.0, 0.005, 0.05, 0.1, 0.12, 0.135, 0.57, 1.0])
    interior = np.isin(nodes, [0.05, 0.12, 0.57])
    np.testing.assert_array_equal(weights, node_weights(nodes, interior))
    # a sample that is a node is never interior, and an off-middle one is refused
    assert _middle(np.array([0.0, 0.01, 0.1]), np.array([0.01, 0.02]))[0].size == 0
    # the nearest sample to the middle of [0, 0.1] is 0.08 here, at r = 0.8: refused
    assert _middle(np.array([0.0, 0.1]), np.array([0.01, 0.08]))[0].size == 0


def test_select_points_keeps_energy_samples_and_steps_as_nodes_and_the_start_first():
    samples = np.array([0.25, 0.5, 0.75, 1.0])
    energy = np.array([False, True, False, True])
    steps = np.array([0.1, 0.5, 1.0])  # two fall on samples: the sample is kept
    source, is_node, weights, energy_rows, rows = select_points(0.0, samples, energy, steps,
                                                                True)
    times = np.concatenate([[0.0], samples, steps])[source + 1]
    np.testing.assert_array_equal(times, [0.0, 0.1, 0.25, 0.5, 0.75, 1.0])
    assert source[0] == -1 and source[3] == 1 and source[5] == 3  # samples win the ties
    np.testing.assert_array_equal(rows, [2, 3, 4, 5])  # full samples: every sample's row
    node_t = times[is_node]
    np.testing.assert_array_equal(node_t[energy_rows], [0.5, 1.0])
    # [0.1, 0.5] holds 0.25 at r = 0.375 (a panel); [0.5, 1.0] holds 0.75 at r = 0.5
    np.testing.assert_array_equal(node_t, times)
    assert weights @ np.ones(node_t.size) == pytest.approx(1.0, rel=1e-14)
    assert weights @ node_t**2 == pytest.approx(1 / 3 - (0.1**3 / 3 - 0.1**2 * 0.05), rel=1e-12)
