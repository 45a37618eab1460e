"""Closed loops of the HEV base design: one compile, no failures, and the controller's
figures within a few percent of their measured values (a regression of the controller
moves them by more; tolerance and rounding changes move them by ~0.1-2 %).

The reference values, at the evaluation version the golden test pins (re-measure them
when it is bumped): 40 s of UDDS: mean speed error 0.0803 mph, J_st
0.002073, J_en 0.01214, J_sc 0, SOC in [0.4902, 0.5], temperatures in [24.56, 27.43] degC,
largest speed error 0.97 mph; the full UDDS (slow): 0.0992 mph, J_st 0.0799, J_en 0.639,
J_sc 3.9e-6 (SOC reaches 0.290, 0.010 below its soft bound; problems/hev/ASSUMPTIONS.md
section 14), SOC in [0.290, 0.5].
"""

import numpy as np
import pytest

from ccdmpc.closedloop import ClosedLoopSettings, DriveCycle, run_closed_loop
from ccdmpc.mpc import MPCSettings
from ccdmpc.study.evaluate import problem_model
from ccdmpc_problems.hev import BASE_DESIGN


@pytest.fixture(scope="module")
def short_run():
    model, spec = problem_model("hev", BASE_DESIGN)
    result = run_closed_loop(model, spec, DriveCycle.builtin("udds"), MPCSettings(),
                             loop_settings=ClosedLoopSettings(until_s=40.0))
    return model, spec, result


def test_short_udds_run_compiles_once_and_never_falls_back(short_run):
    _, _, result = short_run
    assert result.ok, result.reason
    m = result.metrics
    assert m["mpc_compiles"] == 1
    assert m["mpc_failures"] == 0
    assert m["mpc_calls"] == 20  # dt = 1 s, two inputs applied per call, 40 s
    assert m["simulated_s"] == pytest.approx(40.0)


def test_short_udds_run_tracks_and_stays_physical(short_run):
    model, spec, result = short_run
    m = result.metrics
    assert m["mean_abs_speed_error_mph"] == pytest.approx(0.0803, rel=0.05)
    assert m["J_st"] == pytest.approx(0.002073, rel=0.05)
    assert m["J_en"] == pytest.approx(0.01214, rel=0.08)
    assert m["J_sc"] == 0.0
    speed_mph = result.state(spec.tracked.state) / spec.tracked.reference_per_cycle_unit * 2.237
    ref_mph = result.reference / spec.tracked.reference_per_cycle_unit * 2.237
    assert np.max(ref_mph) > 20  # UDDS reaches ~22 mph by 40 s
    assert np.max(np.abs(speed_mph - ref_mph)) < 1.5
    soc = result.state("battery.state_of_charge")
    assert soc.max() == pytest.approx(0.5, abs=1e-6) and soc.min() == pytest.approx(0.4902,
                                                                                    abs=0.002)
    temps = [i for i, u in enumerate(model.state_units) if u == "degC"]
    assert np.all((result.states[:, temps] > 24.0) & (result.states[:, temps] < 28.5))
    assert np.all(np.isfinite(result.states))


@pytest.mark.slow
def test_full_udds_figures_of_the_base_design():
    model, spec = problem_model("hev", BASE_DESIGN)
    result = run_closed_loop(model, spec, DriveCycle.builtin("udds"), MPCSettings())
    assert result.ok, result.reason
    m = result.metrics
    assert m["mean_abs_speed_error_mph"] == pytest.approx(0.0992, rel=0.05)
    assert m["J_st"] == pytest.approx(0.0799, rel=0.05)
    assert m["J_en"] == pytest.approx(0.639, rel=0.05)
    assert m["J_sc"] < 1e-4  # SOC ends 0.010 below its soft bound of 0.3
    soc = result.state("battery.state_of_charge")
    assert 0.28 <= soc.min() <= 0.30 and soc.max() <= 0.5 + 1e-6
