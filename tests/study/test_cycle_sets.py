"""Evaluations over several drive cycles: the weighted aggregate against a hand computation,
failures on one cycle, the manifests' checks, simulate's folders, stored and resumed
studies, and single-cycle manifests whose settings hash is what it always was."""

import json
import math
from pathlib import Path

import pytest
from study_helpers import ROOT, TOY_CYCLE, count_rows, merge

from ccdmpc.cli import main
from ccdmpc.closedloop.cycle import DriveCycle
from ccdmpc.closedloop.record import ClosedLoopResult
from ccdmpc.objectives import ObjectiveSettings
from ccdmpc.study import versions
from ccdmpc.study.cycle_set import CycleSet, WeightedCycle, aggregate_metrics, run_cycle_set
from ccdmpc.study.optimize import run_study
from ccdmpc.study.simulation_manifest import load_simulation_manifest
from ccdmpc.study.store import Store, StoreError
from ccdmpc.study.study_manifest import load_study_manifest

# --------------------------------------------------------------------------- aggregation


def _cycle(name: str) -> DriveCycle:
    return DriveCycle(name, [0.0, 10.0], [0.0, 5.0])


def _stub(J_st, J_sc, J_en, error_mph, soc_violation, calls, wall_s, status="ok", reason=""):
    metrics = {"J_st": J_st, "J_sc": J_sc, "J_en": J_en, "J_size": 7.5,
               "J_tot_m1": -1.0, "J_tot_m4": -1.0,  # per-cycle totals: never aggregated
               "mean_abs_speed_error_mph": error_mph,
               "max_violation": {"SOC": soc_violation, "motor temperature": 0.0},
               "mpc_calls": calls, "mpc_failures": 1, "wall_s": wall_s, "simulated_s": 10.0,
               "energy_audit": {"supplied_MJ": calls / 10.0},
               "prediction_check": {"calls_checked": calls}}
    return ClosedLoopResult(status, reason, metrics, design={"size": 2.0})


SET = CycleSet((WeightedCycle(_cycle("udds"), 1.0), WeightedCycle(_cycle("hwfet"), 2.0),
                WeightedCycle(_cycle("us06"), 0.5)))
STUBS = {"udds": _stub(0.1, 0.0, 0.6, 0.2, 0.0, 10, 1.5),
         "hwfet": _stub(0.4, 0.35, 0.9, 0.5, 0.03, 20, 2.0),
         "us06": _stub(1.0, 1.4, 0.2, 2.0, 0.01, 30, 4.0)}
WEIGHTS = ObjectiveSettings(weights={"J_st": 1.0, "J_sc": 0.5, "J_en": 0.5, "J_size": 0.25})


def test_the_aggregate_is_the_weighted_mean_of_the_per_cycle_figures():
    calls = []
    result = run_cycle_set(SET, lambda c: calls.append(c.name) or STUBS[c.name], WEIGHTS)
    m = result.metrics
    assert calls == ["udds", "hwfet", "us06"] and result.status == "ok"
    # by hand: sum_c w_c J_c / sum_c w_c with w = 1, 2, 0.5 (sum 3.5)
    j_st = (1.0 * 0.1 + 2.0 * 0.4 + 0.5 * 1.0) / 3.5  # = 0.4
    j_sc = (1.0 * 0.0 + 2.0 * 0.35 + 0.5 * 1.4) / 3.5  # = 0.4
    j_en = (1.0 * 0.6 + 2.0 * 0.9 + 0.5 * 0.2) / 3.5  # = 2.5 / 3.5
    assert m["J_st"] == pytest.approx(j_st, rel=1e-12) and j_st == pytest.approx(0.4)
    assert m["J_sc"] == pytest.approx(j_sc, rel=1e-12) and j_sc == pytest.approx(0.4)
    assert m["J_en"] == pytest.approx(j_en, rel=1e-12)
    assert m["J_size"] == 7.5  # the design's own
    # Eq. (4) from the aggregates with the manifest's weights w_i
    assert m["J_tot_m1"] == pytest.approx(1.0 * j_st + 0.5 * j_sc + 0.5 * j_en + 0.25 * 7.5,
                                          rel=1e-12)
    assert m["J_tot_m4"] == pytest.approx(1.0 * j_st ** 4 + 0.5 * j_sc ** 4 + 0.5 * j_en ** 4
                                          + 0.25 * 7.5 ** 4, rel=1e-12)
    assert m["mean_abs_speed_error_mph"] == pytest.approx((0.2 + 2 * 0.5 + 0.5 * 2.0) / 3.5,
                                                          rel=1e-12)
    assert m["max_violation"] == {"SOC": 0.03, "motor temperature": 0.0}
    assert (m["mpc_calls"], m["mpc_failures"]) == (60, 3)
    assert (m["wall_s"], m["simulated_s"]) == (7.5, 30.0)
    assert m["cycle_weights"] == {"udds": 1.0, "hwfet": 2.0, "us06": 0.5}
    # every per-cycle figure is kept as it was
    assert list(m["per_cycle"]) == ["udds", "hwfet", "us06"]
    for name, stub in STUBS.items():
        assert m["per_cycle"][name] == {"status": "ok", "reason": "", **stub.metrics}
    assert result.design == {"size": 2.0}
    assert aggregate_metrics({n: s.metrics for n, s in STUBS.items()}, SET.weights,
                             WEIGHTS)["J_st"] == m["J_st"]


def test_a_failure_on_one_cycle_fails_the_design_and_names_the_cycle():
    reason = "SOC left its physical range [0, 1] at t = 12.00 s (value -0.01)"
    stubs = {**STUBS, "hwfet": _stub(0.4, 0.35, 0.9, 0.5, 0.03, 20, 2.0, "failed", reason)}
    calls = []
    result = run_cycle_set(SET, lambda c: calls.append(c.name) or stubs[c.name], WEIGHTS)
    assert result.status == "failed" and not result.ok
    assert result.reason == f"hwfet: {reason}"
    assert calls == ["udds", "hwfet"]  # the design failed: us06 is not run
    m = result.metrics
    for name in ("J_st", "J_sc", "J_en", "J_tot_m1", "J_tot_m4", "mean_abs_speed_error_mph"):
        assert math.isnan(m[name]), name
    assert m["J_size"] == 7.5
    assert m["per_cycle"]["hwfet"]["status"] == "failed"
    assert m["per_cycle"]["hwfet"]["reason"] == reason
    assert list(m["per_cycle"]) == ["udds", "hwfet"]


def test_an_exception_on_one_cycle_is_that_cycles_failure():
    def run_one(cycle):
        if cycle.name == "us06":
            raise RuntimeError("integrator blew up")
        return STUBS[cycle.name]

    result = run_cycle_set(SET, run_one, WEIGHTS)
    assert result.status == "failed"
    assert result.reason == "us06: RuntimeError: integrator blew up"
    assert math.isnan(result.metrics["J_tot_m4"])


def test_a_cycle_set_needs_two_distinct_cycles_with_positive_weights():
    with pytest.raises(ValueError, match="two or more"):
        CycleSet((WeightedCycle(_cycle("udds"), 1.0),))
    with pytest.raises(ValueError, match="two cycles are named 'udds'"):
        CycleSet((WeightedCycle(_cycle("udds"), 1.0), WeightedCycle(_cycle("udds"), 2.0)))
    with pytest.raises(ValueError, match="us06: weight must be a finite number > 0"):
        CycleSet((WeightedCycle(_cycle("udds"), 1.0), WeightedCycle(_cycle("us06"), 0.0)))


# --------------------------------------------------------------------------- manifests

SECOND_CYCLE = "time_s,speed_mps\n0,0\n2,6\n4,4\n10,4\n"


def _toy_run(tmp_path, run_lines: str, problem: str = "toys.battery_bus") -> Path:
    (tmp_path / "second.csv").write_text(SECOND_CYCLE)
    path = tmp_path / "m.toml"
    path.write_text(f"[run]\nproblem = '{problem}'\n{run_lines}\n[controller]\ndt_s = 0.5\n"
                    "epsilon = 0.25\ntracking_weight = 1.0\n")
    return path


BAD_CYCLE_SETS = [
    ("cycles = { udds = 1.0, nedc = 1.0 }",
     "cycles.nedc: cycle: no built-in drive cycle 'nedc'; built-in: hwfet, udds, us06"),
    ("cycles = { udds = 1.0, hwfet = -1.0 }", "cycles.hwfet: weight must be a number > 0"),
    ("cycles = { udds = 0, hwfet = 1.0 }", "cycles.udds: weight must be a number > 0, got 0.0"),
    ("cycles = { udds = 'a lot', hwfet = 1.0 }", "cycles.udds weight must be a number"),
    ("cycle = 'udds'\ncycles = { udds = 1.0, hwfet = 1.0 }", "cycle and cycles are both given"),
    ("cycles = { udds = 1.0 }", "cycles needs two or more cycles, got 1"),
    ("cycles = 'udds'", "cycles must be a table of cycle = weight"),
    ("cycles = { second.csv = 1.0, udds = 1.0 }", "quote a CSV path"),
    ("cycles = { udds = 1.0, 'sub/udds.csv' = 1.0 }", "drive-cycle file not found"),
]


@pytest.mark.parametrize("run_lines, message", BAD_CYCLE_SETS)
def test_a_bad_cycle_set_is_one_line_and_exit_2(tmp_path, capsys, run_lines, message):
    path = _toy_run(tmp_path, run_lines)
    assert main(["simulate", str(path), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"ccdmpc: error: {path}: [run]") and message in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_two_cycles_of_one_name_are_refused(tmp_path, capsys):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "udds.csv").write_text(SECOND_CYCLE)
    path = _toy_run(tmp_path, "cycles = { udds = 1.0, 'sub/udds.csv' = 1.0 }")
    assert main(["simulate", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cycles: two cycles are named 'udds'" in err and len(err.splitlines()) == 1


def test_until_is_refused_with_several_cycles(tmp_path, capsys):
    path = _toy_run(tmp_path, "cycles = { udds = 1.0, 'second.csv' = 1.0 }")
    assert main(["simulate", str(path), "--quiet", "--until", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ccdmpc: error: --until:") and "several cycles (udds, second)" in err
    assert len(err.splitlines()) == 1


def test_a_cycle_of_the_set_beyond_the_vehicle_is_refused(tmp_path, capsys):
    path = _toy_run(tmp_path, "cycles = { udds = 1.0, 'second.csv' = 1.0 }", problem="hev")
    (tmp_path / "second.csv").write_text("time_s,speed_mps\n0,0\n1,2\n2,100000\n")
    assert main(["simulate", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert ("cycle second: data row 3 (t = 2 s): speed 1e+05 m/s is above the top speed "
            "60 m/s of the vehicle of problem 'hev' (km/h or mph read as m/s?)") in err


def test_a_study_manifest_with_a_bad_cycle_set_writes_nothing(manifest, tmp_path, capsys):
    path = manifest({"run": {"cycle": None, "cycles": {"udds": 1.0, "hwfet": -2.0}}})
    assert main(["optimize", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cycles.hwfet: weight must be a number > 0" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "store.sqlite").exists()


def test_the_shipped_multi_cycle_manifests_load():
    three = load_simulation_manifest(ROOT / "experiments" / "three_cycles.toml")
    base = load_simulation_manifest(ROOT / "experiments" / "validate_base.toml")
    assert three.cycle is None and three.cycle_set.weights == {"udds": 1.0, "hwfet": 1.0,
                                                               "us06": 1.0}
    assert (three.design, three.controller) == (base.design, base.controller)
    robust = load_study_manifest(ROOT / "experiments" / "robust.toml")
    simultaneous = load_study_manifest(ROOT / "experiments" / "simultaneous.toml")
    assert robust.name == "robust" and robust.cycle_set.names == ("udds", "hwfet", "us06")
    assert set(robust.cycle_set.weights.values()) == {1.0}
    assert robust.algorithm == simultaneous.algorithm  # ga, 90 x 20, the same seed
    assert robust.variables == simultaneous.variables and len(robust.variables.free) == 9
    assert robust.settings()["cycles"][2]["name"] == "us06"


# --------------------------------------------------------------------------- settings hash

#: Settings hashes that stored single-cycle studies carry, each with the settings it was
#: computed from: ``{manifest: {"hash", "settings"}}`` for three shipped study manifests and
#: the toy study of these tests (``toy``, study_helpers.BASE). A single-cycle manifest must
#: keep them, or those stores no longer resume.
SINGLE_CYCLE = json.loads((ROOT / "tests" / "data" / "single_cycle_settings.json").read_text())
#: The pictures of MPCSettings, PlantSettings and ObjectiveSettings: their defaults belong to
#: the MPC, model and objective layers (a changed default changes every hash on purpose).
SETTINGS_CLASSES = ("controller", "plant", "objectives")
#: The key of one toy design under the toy's model version, a fixed evaluation version and
#: the toy's stored settings hash.
TOY_MODEL_VERSION = "2f7e17fde313201af7b956ea6f795d68963dd9ceb6b37a19e3f08b9518536d7c"
PINNED_TOY_KEY = "7ada123813c07efaa6c8412f1b7250cc969c20316dae6ffb2593a9cf0118c098"


def _single_cycle_settings(name, manifest):
    path = manifest() if name == "toy" else ROOT / "experiments" / name
    m = load_study_manifest(path)
    assert m.cycle_set is None
    return m


@pytest.mark.parametrize("name", sorted(SINGLE_CYCLE))
def test_single_cycle_settings_hashes_are_unchanged(name, manifest):
    stored = SINGLE_CYCLE[name]
    assert versions.digest(stored["settings"]) == stored["hash"]
    m = _single_cycle_settings(name, manifest)
    now = m.settings()
    assert set(now) == set(stored["settings"]) and "cycles" not in now
    for key in set(now) - set(SETTINGS_CLASSES):  # problem, cycle, until_s, limits
        assert now[key] == stored["settings"][key], key
    # with the settings classes' pictures as they were, the hash is the stored one
    assert versions.digest({**now, **{k: stored["settings"][k] for k in SETTINGS_CLASSES}}) \
        == stored["hash"]
    if all(now[k] == stored["settings"][k] for k in SETTINGS_CLASSES):
        assert m.settings_hash() == stored["hash"]


def test_a_single_cycle_toy_design_keeps_its_evaluation_key():
    key = versions.evaluation_key(TOY_MODEL_VERSION, "CODE", SINGLE_CYCLE["toy"]["hash"],
                                  {"parallel_strings": 2.0},
                                  {"dt_s": 1.0, "epsilon": 0.25, "tracking_weight": 100.0})
    assert key == PINNED_TOY_KEY


def test_the_settings_hash_of_a_cycle_set_holds_its_cycles_weights_and_order(manifest):
    def hash_of(cycles, name):
        return load_study_manifest(manifest({"run": {"cycle": None, "cycles": cycles}},
                                            name=name)).settings_hash()

    two = {str(TOY_CYCLE): 1.0, "udds": 1.0}
    base = hash_of(two, "a.toml")
    assert base != load_study_manifest(manifest(name="single.toml")).settings_hash()
    assert hash_of({str(TOY_CYCLE): 1.0, "udds": 2.0}, "b.toml") != base
    assert hash_of({"udds": 1.0, str(TOY_CYCLE): 1.0}, "c.toml") != base
    assert hash_of({str(TOY_CYCLE): 1.0, "hwfet": 1.0}, "d.toml") != base
    assert hash_of(dict(two), "e.toml") == base


# --------------------------------------------------------------------------- simulate


def _without_timings(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if not k.endswith("_s") or k == "simulated_s"}


def test_simulate_writes_one_folder_per_cycle_and_the_aggregate(tmp_path, capsys):
    (tmp_path / "toy_cycle.csv").write_text(TOY_CYCLE.read_text())
    path = _toy_run(tmp_path, "cycles = { 'toy_cycle.csv' = 1.0, 'second.csv' = 3.0 }\n"
                              "until_s = 2.0")
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--quiet", "--out", str(out)]) == 0
    assert "cycle second (weight 3): ok" in capsys.readouterr().out
    total = json.loads((out / "metrics.json").read_text())
    per = {n: json.loads((out / n / "metrics.json").read_text())
           for n in ("toy_cycle", "second")}
    for name, metrics in per.items():
        assert metrics["simulated_s"] == 2.0  # until_s cuts each cycle
        assert (out / name / "trajectories.png").stat().st_size > 1000
        single = tmp_path / f"single_{name}"
        assert main(["simulate", str(path), "--quiet", "--cycle", str(tmp_path / f"{name}.csv"),
                     "--until", "2", "--out", str(single)]) == 0
        # each cycle's closed loop is exactly the single-cycle one
        for file in ("trajectories.csv", "inputs.csv"):
            assert (out / name / file).read_bytes() == (single / file).read_bytes()
        alone = json.loads((single / "metrics.json").read_text())
        assert _without_timings(metrics) == _without_timings(alone)
        assert _without_timings(total["per_cycle"][name]) == _without_timings(
            {k: v for k, v in alone.items() if k != "design"})
    assert total["status"] == "ok" and total["cycle_weights"] == {"toy_cycle": 1.0,
                                                                  "second": 3.0}
    for key in ("J_st", "J_en", "mean_abs_speed_error_mph"):
        by_hand = (per["toy_cycle"][key] + 3.0 * per["second"][key]) / 4.0
        assert total[key] == pytest.approx(by_hand, rel=1e-12, abs=1e-15), key
    assert total["J_size"] == per["second"]["J_size"]
    assert total["mpc_calls"] == per["toy_cycle"]["mpc_calls"] + per["second"]["mpc_calls"]


# --------------------------------------------------------------------------- studies


def _study(manifest, tmp_path, changes=None, name="m.toml"):
    (tmp_path / "second.csv").write_text(SECOND_CYCLE)
    cycles = {str(TOY_CYCLE): 1.0, str(tmp_path / "second.csv"): 2.0}
    base = {"run": {"cycle": None, "cycles": cycles, "until_s": 2.0},
            "algorithm": {"n_gen": 2}}
    return manifest(merge(base, changes or {}), name=name)


def _rows(store_path, study):
    store = Store.open_readonly(store_path)
    try:
        return store.members(study)
    finally:
        store.close()


def _comparable(rows):
    """The stored rows without any timing (top level or per cycle)."""
    out = []
    for r in rows:
        metrics = _without_timings(r["metrics"])
        metrics["per_cycle"] = {c: _without_timings(m)
                                for c, m in metrics.get("per_cycle", {}).items()}
        out.append((r["key"], r["status"], r["reason"], r["J_tot_m4"], metrics))
    return out


def test_a_multi_cycle_study_stores_the_per_cycle_figures_and_resumes(manifest, tmp_path,
                                                                      monkeypatch):
    import ccdmpc.study.worker as worker

    path = _study(manifest, tmp_path)
    reference = run_study(path, store_path=tmp_path / "reference.sqlite", workers=1,
                          progress=False)
    assert reference.n_simulated == 8
    rows = _rows(tmp_path / "reference.sqlite", "toy")
    for row in rows:
        assert row["status"] == "ok", row["reason"]
        per = row["metrics"]["per_cycle"]
        assert set(per) == {"toy_cycle", "second"}  # (the store sorts the JSON keys)
        for figures in per.values():
            for key in ("J_st", "J_sc", "J_en", "mean_abs_speed_error_mph", "max_violation",
                        "energy_audit", "prediction_check", "mpc_calls", "wall_s"):
                assert key in figures, key
            assert figures["simulated_s"] == 2.0
        by_hand = (per["toy_cycle"]["J_st"] + 2.0 * per["second"]["J_st"]) / 3.0
        assert row["J_st"] == pytest.approx(by_hand, rel=1e-12, abs=1e-15)

    calls = []
    real = worker.evaluate_design

    def interrupted(problem, design, cycle, *args, **kwargs):
        if len(calls) == 7:  # three evaluations stored, the fourth's second cycle running
            raise KeyboardInterrupt
        calls.append(cycle.name)
        return real(problem, design, cycle, *args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", interrupted)
    store = tmp_path / "killed.sqlite"
    with pytest.raises(KeyboardInterrupt):
        run_study(path, store_path=store, workers=1, progress=False)
    assert count_rows(store, "evaluations") == 3 and len(calls) == 7

    calls.clear()
    monkeypatch.setattr(worker, "evaluate_design", lambda *a, **k: calls.append(1) or real(
        *a, **k))
    resumed = run_study(path, store_path=store, workers=1, progress=False, resume=True)
    assert resumed.n_from_store == 3 and resumed.n_simulated == 5
    assert len(calls) == 2 * 5  # one closed loop per cycle of each evaluation not stored
    assert _comparable(_rows(store, "toy")) == _comparable(rows)
    assert resumed.best_key == reference.best_key

    # another weight is another study: resuming it under the stored name is refused
    changed = _study(manifest, tmp_path, {"run": {"cycles": {
        str(TOY_CYCLE): 1.0, str(tmp_path / "second.csv"): 3.0}}}, name="changed.toml")
    with pytest.raises(StoreError, match="manifest settings .* changed"):
        run_study(changed, store_path=store, workers=1, progress=False, resume=True)


def test_a_design_failing_on_one_cycle_is_stored_failed_with_the_cycle_named(
        manifest, tmp_path, monkeypatch):
    import ccdmpc.study.worker as worker

    real = worker.evaluate_design

    def fragile(problem, design, cycle, controller, *args, **kwargs):
        if cycle.name == "second" and controller.dt_s == 0.5:
            return ClosedLoopResult.failure("SOC left its physical range", 0.0)
        return real(problem, design, cycle, controller, *args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", fragile)
    path = _study(manifest, tmp_path, {"algorithm": {"pop_size": 6, "n_gen": 1}})
    summary = run_study(path, workers=1, progress=False)
    rows = _rows(tmp_path / "store.sqlite", "toy")
    broken = [r for r in rows if r["design"]["controller"]["dt_s"] == 0.5]
    assert broken, "the seed draws no dt_s = 0.5: pick another"
    for row in broken:
        assert row["status"] == "failed"
        assert row["reason"] == "second: SOC left its physical range"
        assert row["J_st"] is None and row["J_tot_m4"] is None  # not scored
        assert row["metrics"]["per_cycle"]["second"]["status"] == "failed"
        assert row["metrics"]["per_cycle"]["toy_cycle"]["status"] == "ok"
    assert summary.best_design["controller"]["dt_s"] != 0.5
    assert summary.n_failed == len({r["key"] for r in broken})


def test_resimulate_refuses_a_multi_cycle_study(manifest, tmp_path):
    from ccdmpc.study.resimulate import ResimulationError, prepare

    path = _study(manifest, tmp_path)
    with pytest.raises(ResimulationError, match="runs several cycles"):
        prepare("toy", path, [{"settings_hash": "x"}], ("J_st",), "0")
