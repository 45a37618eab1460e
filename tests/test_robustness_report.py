"""The roughness report: its manifest, its runs plan, its statistics and the divergence
analysis, on synthetic records (hand-computed expectations) and the committed sample."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from ccdmpc.results.robustness_report import (
    design_spread,
    floor_lines,
    pairs,
    pooled,
    relative_change,
    sweep_lines,
    write_report,
)
from ccdmpc.study.divergence import departures, growth, signal_scales
from ccdmpc.study.manifest_tables import ManifestError
from ccdmpc.study.robustness import draw_designs, load_manifest, plan_runs

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "experiments" / "robustness" / "robustness.toml"


def test_committed_sample_is_within_the_simultaneous_space():
    from ccdmpc.study.evaluate import composed_problem

    composed = composed_problem("hev")
    bounds = {d.name: (d.lower, d.upper) for d in composed.graph.design_variables}
    choices = composed.problem.controller_choices
    with open(MANIFEST.parent / "designs.csv") as handle:
        rows = list(csv.DictReader(handle))
    names = [r["name"] for r in rows]
    assert len([n for n in names if n.startswith("sample_")]) >= 16
    assert "base" in names and "second_design" in names
    for row in rows:
        for name, (lo, hi) in bounds.items():
            assert lo <= float(row[name]) <= hi
        for name, options in choices.items():
            assert float(row[name]) in options


def test_draw_is_repeatable_and_uniform_over_choices():
    bounds = {"a": (0.0, 1.0), "b": (10.0, 20.0)}
    choices = {"c": (1.0, 2.0, 3.0)}
    one, two = draw_designs(bounds, choices, 300, 5), draw_designs(bounds, choices, 300, 5)
    assert one == two
    assert all(0 <= d["a"] <= 1 and 10 <= d["b"] <= 20 for d in one)
    counts = [sum(d["c"] == o for d in one) for o in (1.0, 2.0, 3.0)]
    assert min(counts) > 70  # 100 expected each


def test_plan_has_every_rerun_and_sweep_point():
    manifest = load_manifest(MANIFEST)
    runs = plan_runs(manifest)
    reruns = [r for r in runs if r.group == "rerun"]
    sweeps = [r for r in runs if r.group == "sweep"]
    assert len(reruns) == len(manifest.designs) * (1 + len(manifest.tolerances))
    assert len(sweeps) == len(manifest.sweep_plants) * len(manifest.sweep_dt_s) \
        * len(manifest.sweep_weights)
    assert len({r.key for r in runs}) == len(runs)
    kept = {r.key for r in runs if r.keep_trajectories}
    assert kept == {f"{d}__{t}" for d in manifest.divergence_designs
                    for t in ("default", f"tol{manifest.divergence_tolerance:g}")}
    assert manifest.sweep_plants["paper_plant_only"]["battery_parallel_strings"] == 4.35


@pytest.mark.parametrize("text, message", [
    ('problem = "hev"\ncycle = "udds"\ndesigns = "d.csv"\ntolerances = [1e-6]\nbogus = 1\n',
     "unknown keys ['bogus']"),
    ('problem = "hev"\ncycle = "udds"\ndesigns = "d.csv"\n', "missing 'tolerances'"),
    ('problem = "hev"\ncycle = "udds"\ndesigns = "d.csv"\ntolerances = [0.0]\n', "> 0"),
    ('problem = "hev"\ncycle = "udds"\ndesigns = "d.csv"\ntolerances = [1e-6]\n'
     '[sweep]\nplants = ["nowhere"]\n', "plant 'nowhere'"),
    ('problem = "hev"\ncycle = "udds"\ndesigns = "d.csv"\ntolerances = [1e-6]\n'
     '[divergence]\ndesigns = ["x"]\ntolerance = 2e-6\n', "tolerance 2e-06 is not"),
])
def test_bad_manifest_is_one_line(tmp_path, text, message):
    (tmp_path / "d.csv").write_text("name,a,dt_s,epsilon,tracking_weight\nx,1,1,0.25,100\n")
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ManifestError) as info:
        load_manifest(path)
    assert message in str(info.value) and "\n" not in str(info.value)


def _record(design, tol, group="rerun", status="ok", dt=1.0, weight=100.0, **figures):
    base = {"J_st": 1.0, "J_en": 1.0, "mean_abs_speed_error_mph": 1.0, "J_tot_m4": 1.0,
            "J_sc": 0.0, "plant_steps": 10}
    base.update(figures)
    base["status"] = status
    key = f"{design}__{'default' if tol is None else f'tol{tol:g}'}" if group == "rerun" \
        else f"sweep__{design}__dt{dt:g}__w{weight:g}"
    return key, {"key": key, "design": design, "group": group, "tolerance": tol,
                 "controller": {"dt_s": dt, "epsilon": 0.25, "tracking_weight": weight},
                 "figures": base}


def test_changes_pool_with_failures_as_100_percent(tmp_path):
    records = dict([_record("a", None, J_st=2.0), _record("a", 1e-6, J_st=2.02),
                    _record("a", 2e-6, J_st=1.9), _record("b", None),
                    _record("b", 1e-6, status="failed", J_st=float("nan"))])
    found = pairs(records)
    changes = sorted(p.changes["J_st"] for p in found)
    assert changes == pytest.approx([0.01, 0.05, 1.0])
    med, p90, top = pooled(changes)
    assert med == pytest.approx(0.05) and top == 1.0
    assert p90 == pytest.approx(0.05 + 0.8 * 0.95)  # numpy's linear rule by hand
    assert relative_change(records["a__tol1e-06"], records["a__default"], "J_en") == 0.0
    for key, record in records.items():
        (tmp_path / f"{key}.json").write_text(json.dumps(record))
    out = tmp_path / "report.md"
    assert not write_report(tmp_path, out, ["# t"])
    text = out.read_text()
    assert "| J_st | 5.00 % |" in text and "**no**" in text
    # the floor: a's 2e-6 rerun (5 %) and b's failure (100 %) are beyond J_st's 3 %
    assert "## Targets not met: the measured floor" in text
    floor = floor_lines(records, found)
    assert "2 of 3 pairs change it by more than 3 %, from 2 of 2 designs:" in floor
    rows = [line for line in floor if line.startswith("| a ") or line.startswith("| b ")]
    assert rows[0].startswith("| b ") and "| 100.00 % |" in rows[0]  # largest first
    # a's runs: J_st 2.0, 2.02, 1.9 -> (2.02 - 1.9) / 2.0
    assert design_spread(records, "a", "J_st") == pytest.approx(0.06)
    assert design_spread(records, "b", "J_st") == 1.0


def test_sweep_checks():
    good = dict(_record("p", None, "sweep", weight=w, J_st=j)
                for w, j in ((10.0, 5.0), (100.0, 3.0), (1000.0, 3.05), (1e4, 3.1)))
    lines, ok = sweep_lines(good)
    assert ok, lines
    worse = dict(good)
    worse.update([_record("p", None, "sweep", weight=1e4, J_st=3.3)])  # 3.3 > 1.03 * 3.05
    assert not sweep_lines(worse)[1]
    flat = dict(_record("p", None, "sweep", weight=w, J_st=j)
                for w, j in ((10.0, 5.0), (1000.0, 4.6)))  # only 8 % below
    assert not sweep_lines(flat)[1]


def test_departures_by_hand():
    t = np.arange(5.0)
    states = np.array([[0.0, 10.0], [1.0, 10.0], [2.0, 10.0], [3.0, 10.0], [4.0, 0.0]])
    other = states.copy()
    other[3, 0] += 0.01  # 0.01 > 1e-3 * range 4
    other[1, 1] += 0.001  # 0.001 < 1e-3 * range 10 = 0.01: not a departure
    inputs = np.zeros((4, 1))
    inputs_b = inputs.copy()
    inputs_b[2, 0] = 0.5
    scales = signal_scales(states, np.array([0.0]), np.array([1.0]))
    assert scales[0] == pytest.approx([4.0, 10.0])
    found = departures(t, (states, inputs), (other, inputs_b), (("x", "y"), ("u",)), scales)
    assert [(d.name, d.kind, d.time_s) for d in found] == [("u", "input", 2.0),
                                                           ("x", "state", 3.0)]
    assert found[1].difference == pytest.approx(0.01)
    assert growth(t, states[:, 0], other[:, 0], (2.0, 3.0, 10.0)) == pytest.approx(
        [0.0, 0.01, 0.01])
    assert math.isclose(found[0].scale, 1.0)
