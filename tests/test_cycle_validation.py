"""The cross-cycle validation: its manifest, its plan, resuming, the report's tables, the
spread and the target checks (synthetic records, expectations by hand), and one short
closed loop of the battery-electric vehicle through the worker."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import pytest

from ccdmpc.cli import main
from ccdmpc.results.cycle_validation_report import (
    base_table,
    comparison_table,
    meets,
    rerun_spread,
    spread_cell,
    spread_table,
    write_report,
)
from ccdmpc.study import cycle_validation
from ccdmpc.study.cycle_validation import (
    KEPT_AUDIT_MORE,
    KEPT_MORE,
    missing,
    plan_runs,
    run_all,
    run_and_keep,
)
from ccdmpc.study.cycle_validation_manifest import (
    CycleValidationManifest,
    Targets,
    load_cycle_validation,
)
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.robustness import KEPT, KEPT_AUDIT, KEPT_CHECK
from ccdmpc.study.run_records import is_current, read_record, write_record

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "experiments" / "bev" / "validation.toml"
BEV_BASE = ROOT / "experiments" / "bev" / "validate_base.toml"
HEV_BASE = ROOT / "experiments" / "validate_base.toml"


# --- the manifest -------------------------------------------------------------------------

def test_the_committed_manifest():
    m = load_cycle_validation(MANIFEST)
    assert (m.problem, m.cycles) == ("bev", ("udds", "hwfet", "us06"))
    assert m.base.resolve() == BEV_BASE and m.comparison_base.resolve() == HEV_BASE
    assert m.comparison_problem == "hev" and m.workers == 2
    assert m.tolerances == (2e-6, 3e-6, 7e-6, 1e-5)
    assert m.targets == Targets({"udds": 1.0}, 0, 0.0, 1e-4, 0.95)
    assert m.peaks["battery surface temperature (degC)"] == ("battery surface temperature",)
    assert "rectifier temperature" in m.peaks["power-electronics temperature (degC)"]


GOOD = (f'problem = "bev"\nbase = "{BEV_BASE}"\ncycles = ["udds", "hwfet"]\n'
        'tolerances = [2e-6]\n')


@pytest.mark.parametrize("text, message", [
    (GOOD + "bogus = 1\n", "unknown keys ['bogus']"),
    (GOOD.replace('cycles = ["udds", "hwfet"]\n', ""), "missing 'cycles'"),
    (GOOD.replace(f'base = "{BEV_BASE}"\n', ""), "missing 'base'"),
    (GOOD.replace("[2e-6]", "[0.0]"), "tolerances must be a list of numbers > 0"),
    (GOOD.replace('"hwfet"', '"nowhere"'), "no built-in drive cycle 'nowhere'"),
    (GOOD.replace('"hwfet"', '"udds"'), "a cycle is named twice"),
    (GOOD.replace('problem = "bev"', 'problem = "hev"'), "is a manifest of problem 'bev'"),
    (GOOD + "workers = 0\n", "workers must be >= 1"),
    (GOOD + f'[comparison]\nproblem = "hev"\nbase = "{HEV_BASE}"\nextra = 1\n',
     "[comparison]: unknown keys ['extra']"),
    (GOOD + f'[comparison]\nproblem = "bev"\nbase = "{HEV_BASE}"\n',
     "is a manifest of problem 'hev', not 'bev'"),
    (GOOD + "[targets]\nmean_error = 1.0\n", "[targets]: unknown keys ['mean_error']"),
    (GOOD + "[targets]\nmean_error_mph = { us06 = 1.0 }\n", "names cycle 'us06'"),
    (GOOD + '[targets]\nmpc_failures = "none"\n', "mpc_failures must be an integer"),
    (GOOD + '[peaks]\nhot = ["rectifier temperature"]\n',
     "no problem of this manifest has a bound named 'rectifier temperature'"),
    (GOOD + '[peaks]\nhot = "inverter temperature"\n', "must be a list of bound names"),
])
def test_a_bad_manifest_is_one_line(tmp_path, text, message):
    path = tmp_path / "validation.toml"
    path.write_text(text)
    with pytest.raises(ManifestError) as info:
        load_cycle_validation(path)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_bad_manifest_exits_2_with_one_line(tmp_path, capsys):
    path = tmp_path / "validation.toml"
    path.write_text(GOOD + "bogus = 1\n")
    code = main(["validate-cycles", str(path), "--out", str(tmp_path / "out"),
                 "--report", str(tmp_path / "report.md")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown keys ['bogus']" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "report.md").exists()


# --- the plan and resuming ----------------------------------------------------------------

@pytest.fixture(scope="module")
def short_plan():
    """The committed manifest's runs, every closed loop cut at 20 s."""
    manifest = load_cycle_validation(MANIFEST)
    return manifest, plan_runs(manifest, 20.0)


def test_the_plan(short_plan):
    manifest, runs = short_plan
    keys = [r.key for r in runs]
    assert len(keys) == len(set(keys)) == 3 * 5 + 3
    subject = [r for r in runs if r.role == "subject"]
    assert {(r.cycle.name, r.tolerance) for r in subject} == {
        (c, t) for c in manifest.cycles for t in (None, *manifest.tolerances)}
    assert {(r.problem, r.cycle.name, r.tolerance) for r in runs if r.role == "comparison"} \
        == {("hev", c, None) for c in manifest.cycles}
    for r in runs:
        # the manifests' own tolerances: the BEV's 5e-6, the HEV's default 1e-5
        default = 5e-6 if r.role == "subject" else 1e-5
        expected = default if r.tolerance is None else r.tolerance
        assert r.plant.rtol == r.plant.atol == expected and r.limits.until_s == 20.0
        assert r.identity["settings"]["limits"]["until_s"] == 20.0
    assert len({json.dumps(r.identity, sort_keys=True) for r in runs}) == len(runs)
    assert subject[0].design["battery_parallel_strings"] == 13.0


def _synthetic_run(key: str, version: str = "v1"):
    return SimpleNamespace(key=key, identity={"evaluation_version": version,
                                              "settings": {"x": [1.0, 2.0]}})


def test_resuming_runs_only_what_is_missing_or_stale(tmp_path, monkeypatch):
    runs = [_synthetic_run(k) for k in ("a", "b", "c", "d")]
    folder = tmp_path / "runs"
    folder.mkdir()
    write_record(folder, "a", {"evaluation_version": "v1", "settings": {"x": (1.0, 2.0)},
                               "mark": "kept"})
    write_record(folder, "b", {"evaluation_version": "v0", "settings": {"x": [1.0, 2.0]}})
    (folder / "c.json.part").write_text('{"evaluation_version": "v1"')  # a killed write
    write_record(folder, "d", {"evaluation_version": "v1", "settings": {"x": [1.0, 2.0]},
                               "mark": "kept"})
    assert [r.key for r in missing(runs, folder)] == ["b", "c"]
    ran = []

    def fake_evaluate(run):
        ran.append(run.key)
        return {**run.identity, "key": run.key, "mark": "new"}

    monkeypatch.setattr(cycle_validation, "plan_runs", lambda manifest, until_s: runs)
    monkeypatch.setattr(cycle_validation, "evaluate_run", fake_evaluate)
    for r in runs:
        r.cycle, r.tolerance = SimpleNamespace(duration_s=1.0), None
    records = run_all(SimpleNamespace(workers=2), tmp_path, echo=lambda line: None,
                      executor=lambda n: ThreadPoolExecutor(n))
    assert sorted(ran) == ["b", "c"]
    assert [records[k]["mark"] for k in "abcd"] == ["kept", "new", "new", "kept"]
    assert list(folder.glob("*.part")) == []  # c's half-written file is replaced
    ran.clear()
    run_all(SimpleNamespace(workers=2), tmp_path, echo=lambda line: None,
            executor=lambda n: ThreadPoolExecutor(n))
    assert ran == []  # every record is there now


def test_records_are_written_whole(tmp_path):
    write_record(tmp_path, "k", {"a": 1})
    assert read_record(tmp_path, "k") == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["k.json"]
    assert read_record(tmp_path, "nothing") is None
    assert not is_current(None, {"a": 1}) and not is_current({"a": 2}, {"a": 1})


# --- the report, on synthetic records -----------------------------------------------------

TARGETS = Targets({"udds": 1.0}, 0, 0.0, 1e-4, 0.95)
BOUNDS = ("SOC", "inverter temperature")


def _manifest(**changes) -> CycleValidationManifest:
    values = dict(path=Path("m.toml"), problem="car", base=Path("car.toml"),
                  cycles=("udds", "hwfet"), tolerances=(2e-6, 3e-6), workers=2,
                  comparison_problem="other", comparison_base=Path("other.toml"),
                  peaks={"pe (degC)": ("inverter temperature", "rectifier temperature")},
                  targets=TARGETS)
    values.update(changes)
    return CycleValidationManifest(**values)


def _record(role, cycle, tol, status="ok", violations=None, ranges=None, **figures):
    base = {"status": status, "reason": "" if status == "ok" else "it broke",
            "simulated_s": 20.0, "mean_abs_speed_error_mph": 0.5, "J_st": 2.0, "J_sc": 0.0,
            "J_en": 1.0, "mpc_failures": 0, "audit.balance_residual_rel": 1e-5,
            "check.soc_delta_corr": 0.99, "check.soc_delta_bias_rel": 0.1,
            "check.battery_current_corr": 0.99, "audit.supplied_MJ": 0.0,
            "audit.stored_charge_state_MJ": -1.5, "audit.dissipated_MJ": 1.4,
            "process_wall_s": 30.0}
    violations = violations or dict.fromkeys(BOUNDS, 0.0)
    base.update({f"max_violation.{k}": v for k, v in violations.items()})
    base.update(figures)
    key = f"{role}__{cycle}__{'default' if tol is None else f'tol{tol:g}'}"
    return key, {"key": key, "role": role, "cycle": cycle, "tolerance": tol,
                 "settings": {"plant": {"rtol": 1e-5, "atol": 1e-5},
                              "limits": {"until_s": None}},
                 "figures": base, "max_violation": violations,
                 "bounded_ranges": ranges or {"inverter temperature": [25.0, 30.0]}}


def _records():
    return dict([
        _record("subject", "udds", None, mean_abs_speed_error_mph=0.9,
                **{"check.soc_delta_corr": 0.94}),
        _record("subject", "udds", 2e-6, J_st=2.02, mean_abs_speed_error_mph=0.9,
                J_sc=0.003),
        _record("subject", "udds", 3e-6, J_st=1.9, mean_abs_speed_error_mph=0.9),
        _record("subject", "hwfet", None, mean_abs_speed_error_mph=1.5,
                violations={"SOC": 0.0, "inverter temperature": 0.1},
                **{"audit.balance_residual_rel": -2e-4}),
        _record("subject", "hwfet", 2e-6, status="failed", J_st=None),
        _record("comparison", "udds", None,
                ranges={"inverter temperature": [25.0, 31.0],
                        "rectifier temperature": [25.0, 40.0]}, J_en=2.5),
    ])


def _row(lines, label):
    return next(line for line in lines if line.startswith(f"| {label} |"))


def test_base_table_marks_each_target():
    lines, unmet = base_table(_manifest(), _records())
    assert {line.count("|") for line in lines} == {6}  # 5 columns in every row
    assert _row(lines, "mean speed error (mph)") == (
        "| mean speed error (mph) | ≤ 1 on udds | 0.9 (met) | 1.5 | yes |")
    assert _row(lines, "worst violation: inverter temperature").endswith(
        "| 0 (met) | 0.1 (**not met**) | **no** (hwfet) |")
    assert "| -0.0002 (**not met**) |" in _row(lines, "energy audit: balance_residual_rel")
    assert _row(lines, "prediction check: soc_delta_corr").startswith(
        "| prediction check: soc_delta_corr | ≥ 0.95 | 0.94 (**not met**) | 0.99 (met) |")
    assert unmet == ["worst violation: inverter temperature on hwfet",
                     "energy audit: balance_residual_rel on hwfet",
                     "prediction check: soc_delta_corr on udds"]
    # a cycle without its run misses every target there
    records = {k: v for k, v in _records().items() if "hwfet__default" not in k}
    lines, unmet = base_table(_manifest(), records)
    assert "status on hwfet" in unmet and "| not run (**not met**) |" in _row(lines, "status")


@pytest.mark.parametrize("key, cycle, value, expected", [
    ("mean_abs_speed_error_mph", "udds", 1.0, True),
    ("mean_abs_speed_error_mph", "udds", 1.01, False),
    ("mean_abs_speed_error_mph", "us06", 5.0, None),
    ("mean_abs_speed_error_mph", "udds", None, False),
    ("mpc_failures", "hwfet", 1, False),
    ("mpc_failures", "hwfet", 0, True),
    ("max_violation.SOC", "us06", 1e-9, False),
    ("audit.balance_residual_rel", "us06", -9e-5, True),
    ("audit.balance_residual_rel", "us06", float("nan"), False),
    ("check.soc_delta_corr", "udds", 0.95, True),
    ("check.soc_delta_corr", "udds", 0.9499, False),
    ("status", "udds", "failed", False),
    ("J_st", "udds", 1e9, None),
])
def test_target_checks(key, cycle, value, expected):
    assert meets(key, cycle, value, TARGETS) is expected


def test_spread_by_hand():
    records = _records()
    default, reruns = records["subject__udds__default"], [
        records["subject__udds__tol2e-06"], records["subject__udds__tol3e-06"]]
    # J_st: |2.02 - 2| / 2 = 1 %, |1.9 - 2| / 2 = 5 % -> 5 % at 3e-6
    spread = rerun_spread(default, reruns, "J_st")
    assert spread.change == pytest.approx(0.05) and spread.tolerance == 3e-6
    assert spread_cell(spread) == "5.00 % (3e-06)"
    assert spread_cell(rerun_spread(default, reruns, "J_en")) == "0.00 %"
    # J_sc is 0 in the default run and 0.003 in the 2e-6 rerun
    assert spread_cell(rerun_spread(default, reruns, "J_sc")) == "from 0 to 0.003 (2e-06)"
    # hwfet's one rerun failed: 100 %
    hwfet = rerun_spread(records["subject__hwfet__default"],
                         [records["subject__hwfet__tol2e-06"]], "J_st")
    assert hwfet.change == 1.0 and spread_cell(hwfet) == "100.00 % (2e-06)"
    lines = spread_table(_manifest(), records)
    assert {line.count("|") for line in lines} == {4}
    assert _row(lines, "reruns") == "| reruns | 2 of 2 ok | 0 of 1 ok (failed: 2e-06) |"
    assert _row(lines, "J_st") == "| J_st | 5.00 % (3e-06) | 100.00 % (2e-06) |"
    assert not any(line.startswith("| status |") for line in lines)


def test_comparison_table():
    lines = comparison_table(_manifest(), _records())
    assert {line.count("|") for line in lines} == {6}
    assert lines[0] == "| figure | udds: car | udds: other | hwfet: car | hwfet: other |"
    # the comparison's peak is over the bounds it has (rectifier 40 > inverter 31)
    assert _row(lines, "peak pe (degC)") == "| peak pe (degC) | 30 | 40 | 30 | not run |"
    assert _row(lines, "J_en") == "| J_en | 1 | 2.5 | 1 | not run |"
    assert _row(lines, "battery stored-energy change (MJ)").startswith(
        "| battery stored-energy change (MJ) | -1.5 | -1.5 |")


def test_the_report(tmp_path):
    folder = tmp_path / "runs"
    folder.mkdir()
    for key, record in _records().items():
        write_record(folder, key, record)
    out = tmp_path / "report.md"
    assert not write_report(_manifest(), folder, out, 90.0, "ccdmpc validate-cycles m.toml")
    text = out.read_text()
    assert "evaluation version " in text and "6 closed loops (of 8 planned)" in text
    # 6 records of 30 s each: 3 min of worker time, 1.5 min on 2 workers
    assert "took 3.0 min of worker time in all (about 1.5 min on 2 workers)" in text
    assert "this invocation ran for 1.5 min" in text and "cut at" not in text
    assert "3 targets not met: " in text and "## Beside other" in text
    # every target met: True
    good = dict([_record("subject", c, t) for c in ("udds", "hwfet")
                 for t in (None, 2e-6, 3e-6)])
    for path in folder.iterdir():
        path.unlink()
    for key, record in good.items():
        write_record(folder, key, record)
    assert write_report(_manifest(comparison_problem=None, comparison_base=None), folder,
                        out, 1.0, "c")
    assert "Every target is met." in out.read_text() and "## Beside" not in out.read_text()


# --- one short closed loop through the worker ---------------------------------------------

def test_a_short_closed_loop_through_the_worker(short_plan, tmp_path):
    from ccdmpc.problem import get_problem

    _, runs = short_plan
    run = next(r for r in runs if r.key == "subject__udds__default")
    assert run_and_keep(run, str(tmp_path)) == run.key
    record = read_record(tmp_path, run.key)
    assert is_current(record, run.identity) and missing([run], tmp_path) == []
    figures = record["figures"]
    assert figures["status"] == "ok" and figures["simulated_s"] == pytest.approx(20.0)
    expected = {*KEPT, *KEPT_MORE, "process_wall_s"} | {
        f"audit.{k}" for k in (*KEPT_AUDIT, *KEPT_AUDIT_MORE)} | {
        f"check.{k}" for k in KEPT_CHECK}
    bounds = {b.name or b.state for b in get_problem("bev").control_spec().bounds}
    expected |= {f"max_violation.{b}" for b in bounds}
    assert set(figures) == expected
    assert set(record["max_violation"]) == set(record["bounded_ranges"]) == bounds
    assert (record["role"], record["problem"], record["cycle"], record["tolerance"]) == (
        "subject", "bev", "udds", None)
    assert figures["audit.supplied_MJ"] == 0.0 and figures["audit.dissipated_MJ"] > 0
    assert figures["mpc_failures"] == 0 and figures["mpc_calls"] == 10
