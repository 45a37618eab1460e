"""The shipped drive cycles, selectable by name, and the vehicle limits a problem declares:
a cycle beyond them (most likely in other units) is refused when it is loaded."""

import fnmatch
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ccdmpc.cli import main
from ccdmpc.closedloop.cycle import CycleError, DriveCycle, builtin_names
from ccdmpc.problem import ProblemError, VehicleLimits, get_problem

ROOT = Path(__file__).resolve().parents[1]
CYCLES = ROOT / "ccdmpc" / "data" / "cycles"
#: (data rows, duration s, top speed m/s) of each shipped cycle, from its CSV.
SHIPPED = {"udds": (1370, 1369.0, 25.3476), "hwfet": (766, 765.0, 26.7781),
           "us06": (601, 600.0, 35.8973)}


def test_three_epa_cycles_ship_and_load_by_name():
    assert builtin_names() == ("hwfet", "udds", "us06")
    for name, (rows, duration, top) in SHIPPED.items():
        cycle = DriveCycle.builtin(name)
        assert cycle.name == name
        assert cycle.time_s.size == rows and cycle.duration_s == duration
        assert cycle.speed_mps.max() == top
        assert np.all(np.diff(cycle.time_s) == 1.0)  # one sample per second


def test_the_cycles_are_package_data():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    patterns = data["package-data"]["ccdmpc"]
    for file in ("udds.csv", "hwfet.csv", "us06.csv", "README.md"):
        assert (CYCLES / file).is_file()
        assert any(fnmatch.fnmatch(f"data/cycles/{file}", p) for p in patterns), file
    readme = (CYCLES / "README.md").read_text()
    assert all(f"`{n}.csv`" in readme for n in SHIPPED)
    assert "/work" not in readme and "shared" not in readme


def test_an_unknown_builtin_name_lists_the_known_ones():
    with pytest.raises(CycleError, match="no built-in drive cycle 'nedc'; built-in: hwfet, "
                                         "udds, us06"):
        DriveCycle.builtin("nedc")


def test_the_hev_declares_its_vehicle_limits_and_the_epa_cycles_pass_with_margin():
    limits = get_problem("hev").vehicle_limits
    assert limits.top_speed_mps == pytest.approx(60.0)  # 1.2 x 180 km/h
    assert limits.max_acceleration_mps2 == 6.0
    assert "180 km/h" in limits.source
    for name in SHIPPED:
        cycle = DriveCycle.builtin(name)
        cycle.check_limits(limits.top_speed_mps, limits.max_acceleration_mps2)
        rise = np.max(np.diff(cycle.speed_mps) / np.diff(cycle.time_s))
        assert cycle.speed_mps.max() < 0.65 * limits.top_speed_mps, name
        assert rise < 0.65 * limits.max_acceleration_mps2, name
    # US06 is the demanding one: 80.3 mph, 3.76 m/s^2
    us06 = DriveCycle.builtin("us06")
    assert np.max(np.diff(us06.speed_mps)) == pytest.approx(3.755138)


def test_a_cycle_at_100000_mps_is_refused_with_row_value_limit_and_hint():
    cycle = DriveCycle("fast", np.array([0.0, 1.0, 2.0]), np.array([0.0, 5.0, 1e5]))
    with pytest.raises(CycleError) as info:
        cycle.check_limits(60.0, None, "the car")
    message = str(info.value)
    assert "data row 3 (t = 2 s)" in message and "1e+05 m/s" in message
    assert "top speed 60 m/s of the car" in message and "km/h or mph read as m/s?" in message


def test_the_udds_scaled_by_3_6_is_refused():
    udds = DriveCycle.builtin("udds")
    limits = get_problem("hev").vehicle_limits
    scaled = DriveCycle("udds_kmh", udds.time_s, udds.speed_mps * 3.6)
    with pytest.raises(CycleError, match="top speed 60 m/s") as info:
        scaled.check_limits(limits.top_speed_mps, limits.max_acceleration_mps2)
    first = int(np.flatnonzero(scaled.speed_mps > 60.0)[0])
    assert f"data row {first + 1} (t = {udds.time_s[first]:g} s)" in str(info.value)


def test_a_steep_rise_is_refused_a_hard_stop_is_not():
    jump = DriveCycle("jump", np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 2.0, 12.0, 0.0]))
    with pytest.raises(CycleError, match=r"data rows 2-3 \(t = 1-2 s\): speed rises at 10 "
                                         r"m/s\^2, above the maximum acceleration 6 m/s\^2"):
        jump.check_limits(60.0, 6.0)
    stop = DriveCycle("stop", np.array([0.0, 1.0, 2.0]), np.array([0.0, 5.0, 0.0]))
    stop.check_limits(60.0, 6.0)  # -5 m/s^2: braking is not limited
    jump.check_limits(None, None)  # no limits: nothing checked


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan"), True, "60"])
def test_vehicle_limits_must_be_positive_numbers(bad):
    with pytest.raises(ProblemError, match="top_speed_mps must be a finite number > 0"):
        VehicleLimits(top_speed_mps=bad)


def _manifest(tmp_path, run_lines: str, problem: str = "hev") -> Path:
    path = tmp_path / "m.toml"
    path.write_text(f"[run]\nproblem = '{problem}'\n{run_lines}\n")
    return path


def _fast_csv(tmp_path, factor: float = 3.6) -> Path:
    udds = DriveCycle.builtin("udds")
    path = tmp_path / "udds_kmh.csv"
    lines = ["time_s,speed_mps"] + [f"{t:g},{v * factor:.6g}"
                                    for t, v in zip(udds.time_s, udds.speed_mps, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_simulate_refuses_a_manifest_cycle_beyond_the_vehicle(tmp_path, capsys):
    _fast_csv(tmp_path)
    path = _manifest(tmp_path, "cycle = 'udds_kmh.csv'")
    assert main(["simulate", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("ccdmpc: error:")
    assert "udds_kmh: data row" in err
    assert "top speed 60 m/s of the vehicle of problem 'hev'" in err
    assert "km/h or mph read as m/s?" in err
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_simulate_refuses_a_cycle_option_beyond_the_vehicle(tmp_path, capsys):
    fast = _fast_csv(tmp_path)
    path = _manifest(tmp_path, "cycle = 'udds'")
    assert main(["simulate", str(path), "--quiet", "--cycle", str(fast)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"ccdmpc: error: --cycle {fast}: cycle udds_kmh: data row")


def test_a_problem_without_vehicle_limits_is_not_checked(tmp_path):
    from ccdmpc.study.simulation_manifest import load_simulation_manifest

    _fast_csv(tmp_path, factor=1000.0)
    assert get_problem("toys.battery_bus").vehicle_limits is None
    manifest = load_simulation_manifest(_manifest(tmp_path, "cycle = 'udds_kmh.csv'",
                                                  problem="toys.battery_bus"))
    assert manifest.cycle.speed_mps.max() > 1e4


def test_the_hev_limits_are_documented_with_their_source():
    from ccdmpc_problems.hev import vehicle

    text = (ROOT / "problems" / "hev" / "ASSUMPTIONS.md").read_text()
    section = text[text.index("Vehicle limits for drive cycles"):]
    assert vehicle.REFERENCE_TOP_SPEED_MPS * 3.6 == pytest.approx(180.0)
    assert f"{vehicle.TOP_SPEED_MPS:g} m/s" in section and "180 km/h" in section
    assert f"{vehicle.MAX_ACCELERATION_MPS2:g} m/s²" in section
    assert f"{vehicle.REFERENCE_0_TO_100_KMH_S:g} s" in section and "Prius" in section
