"""An objective of one's own is a module outside ccdmpc with an ``OBJECTIVES`` list, named in
a manifest (``[objectives] module = ...``) or by a problem (``Problem.objectives_module``).
The test declares a toy objective so (``tests/conftest.py``: the input effort, in a module
on ``sys.path``) and follows its value to J_tot, the manifest weights, the store and the
run summary; manifests without a module hash exactly as they always have."""

from __future__ import annotations

import importlib
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from ccdmpc.closedloop import ClosedLoopSettings, DriveCycle, run_closed_loop
from ccdmpc.model import build_model
from ccdmpc.mpc import MPCSettings
from ccdmpc.objectives import (
    PAPER_OBJECTIVES,
    Objective,
    ObjectiveAccumulator,
    ObjectiveSettings,
    RunData,
    metric_names,
    objective_metrics,
)
from ccdmpc.problem import Problem, ProblemError
from ccdmpc.study.manifest_tables import ManifestError, objective_settings_from_table
from ccdmpc.study.simulate import summary_table
from ccdmpc.study.simulation_manifest import load_simulation_manifest
from ccdmpc.study.store import Store
from ccdmpc.study.versions import digest
from ccdmpc_problems.toys import battery_bus

ROOT = Path(__file__).resolve().parents[1]
EFFORT_SCALE = 1e-3
PAPER = ("J_st", "J_sc", "J_en", "J_size")
#: Digests of two objective settings without a module, computed by the code before objective
#: modules existed: a manifest that names none must hash as it always has.
DEFAULT_DIGEST = "a0ece34f4c2c83731eff0274c6529700e79686b0d30f425696563c1cdd60e87a"
CHANGED_DIGEST = "a2bec8dbac302c16064ed48dc9ff3adb69ff0033c36a1ac93410e69fb755f3f9"


def effort_by_hand(result) -> float:
    """The oracle: a plain loop over the holds of the returned record."""
    total = 0.0
    for k in range(len(result.times_s) - 1):
        dt = result.times_s[k + 1] - result.times_s[k]
        total += dt * sum(u * u for u in result.inputs[k])
    return EFFORT_SCALE * total


def toy_run(objective_settings, until=5.0):
    model = build_model(battery_bus.build_system())
    cycle = DriveCycle.from_csv(ROOT / "experiments" / "toy_cycle.csv")
    return run_closed_loop(model, battery_bus.control_spec(), cycle, MPCSettings(dt_s=0.5),
                           objective_settings=objective_settings,
                           loop_settings=ClosedLoopSettings(until_s=until))


def test_without_a_module_the_objectives_and_hashes_are_the_papers(objective_module):
    objective_module()  # a module exists, but no setting names it
    settings = ObjectiveSettings()
    assert settings.objective_names() == PAPER and settings.modules == ()
    assert metric_names() == (*PAPER, "J_tot_m1", "J_tot_m4")
    assert list(settings.table()) == ["sample_interval_s", "energy_sample_interval_s",
                                      "w_st", "w_sc", "w_en", "w_size"]
    assert digest(settings) == DEFAULT_DIGEST
    changed = objective_settings_from_table(
        {"sample_interval_s": 0.02, "w_st": 0.25, "w_size": 1}, "[objectives]")
    assert digest(changed) == CHANGED_DIGEST


def test_a_module_adds_its_objectives_after_the_papers(objective_module):
    name = objective_module()
    settings = objective_settings_from_table({"module": name, "w_effort": 2.0, "w_st": 0.5},
                                             "[objectives]")
    assert settings.modules == (name,)
    assert settings.objective_names() == (*PAPER, "J_effort")
    assert settings.metric_names()[-3:] == ("J_effort", "J_tot_m1", "J_tot_m4")
    assert "J_effort" in settings.minimizable_metrics()
    assert settings.weights == {"J_st": 0.5, "J_sc": 0.5, "J_en": 0.5, "J_size": 0.5,
                                "J_effort": 2.0}
    assert settings.objectives()[:4] == PAPER_OBJECTIVES
    assert ObjectiveSettings(modules=(name,)).weights["J_effort"] == 0.25  # its default
    assert ObjectiveSettings().objective_names() == PAPER  # nothing global changed
    table = settings.table()
    assert table["modules"] == [name] and table["w_effort"] == 2.0
    assert table["declared"] == [{"name": "J_effort", "version": "1", "design_only": False}]
    assert digest(settings) != digest(ObjectiveSettings(weights={"J_st": 0.5}))
    source = Path(importlib.import_module(name).__file__).read_text()
    bumped = objective_module(source.replace('default_weight=0.25)',
                                             'default_weight=0.25, version="2")'))
    assert digest(ObjectiveSettings(modules=(bumped,))) != digest(
        ObjectiveSettings(modules=(name,)))


def test_a_declared_objective_flows_to_j_tot_store_and_summary(objective_module, tmp_path):
    name = objective_module()
    settings = objective_settings_from_table({"module": name, "w_effort": 2.0},
                                             "[objectives]")
    result = toy_run(settings)
    assert result.status == "ok", result.reason
    m = result.metrics
    expected = effort_by_hand(result)
    assert expected > 0 and m["J_effort"] == pytest.approx(expected, rel=1e-12)
    for exponent, total in ((1, "J_tot_m1"), (4, "J_tot_m4")):
        by_hand = (sum(0.5 * m[n] ** exponent for n in PAPER) + 2.0 * expected ** exponent)
        assert m[total] == pytest.approx(by_hand, rel=1e-12)

    Store.open(tmp_path / "s.sqlite").close()  # a store made without the objective
    store = Store.open(tmp_path / "s.sqlite")
    session = store.start_session("toy", "serial", 1, False)
    store.add_evaluation(key="k", problem="toys.battery_bus", model_version="m",
                         code_version="c", settings_hash="h", design={"plant": {}},
                         payload={"status": "ok", "reason": "", "metrics": dict(m)},
                         study="toy", session=session, objectives=settings.objective_names())
    store.close()
    with sqlite3.connect(tmp_path / "s.sqlite") as db:
        column = db.execute("SELECT J_effort, J_tot_m1 FROM evaluations").fetchone()
    assert column[0] == pytest.approx(expected, rel=1e-12)
    assert column[1] == m["J_tot_m1"]

    lines = summary_table(result, settings.metric_names()).splitlines()
    line = next(x for x in lines if "J_effort" in x)
    assert float(line.split()[-1]) == pytest.approx(expected, rel=1e-5)


def test_failed_run_keeps_only_design_objectives(objective_module):
    settings = ObjectiveSettings(modules=(objective_module(),))
    run = RunData(ObjectiveAccumulator(1.0, [], [], []), {"a": 2.0}, {"a": 3.0},
                  np.array([0.0, 1.0]), np.zeros((2, 1)), np.array([[2.0]]), ("x",), ("u",))
    ok = objective_metrics(run, settings.weights, objectives=settings.objectives())
    assert ok["J_size"] == pytest.approx(0.1 * 2.0 * 3.0)
    assert ok["J_effort"] == pytest.approx(1e-3 * 4.0)
    assert ok["J_tot_m1"] == pytest.approx(0.5 * 0.6 + 0.25 * 4e-3)
    failed = objective_metrics(run, settings.weights, failed=True,
                               objectives=settings.objectives())
    assert failed["J_size"] == ok["J_size"]
    assert all(math.isnan(failed[n]) for n in ("J_st", "J_effort", "J_tot_m1", "J_tot_m4"))


BAD_MODULES = [
    ("x = 1\n", "declares no OBJECTIVES"),
    ("OBJECTIVES = 3\n", "OBJECTIVES must be a list or tuple"),
    ("OBJECTIVES = []\n", "OBJECTIVES is empty"),
    ("OBJECTIVES = ['J_x']\n", "OBJECTIVES[0] is a str, not a ccdmpc.objectives.Objective"),
    ("raise RuntimeError('broken on purpose')\n",
     "cannot be imported (RuntimeError: broken on purpose)"),
    ("from ccdmpc.objectives import Objective\n"
     "OBJECTIVES = [Objective('J_st', 'again', '1', lambda run: 0.0)]\n",
     "objective 'J_st' of module"),
]


@pytest.mark.parametrize("source, says", BAD_MODULES, ids=[s for _, s in BAD_MODULES])
def test_a_bad_module_is_a_one_line_error(objective_module, source, says):
    name = objective_module(source)
    with pytest.raises(ManifestError, match="m.toml: \\[objectives\\]") as info:
        objective_settings_from_table({"module": name}, "m.toml: [objectives]")
    assert says in str(info.value) and name in str(info.value)
    assert "\n" not in str(info.value)


def test_unknown_names_are_one_line_errors(objective_module):
    where = "m.toml: [objectives]"
    with pytest.raises(ManifestError, match="'no_such_module_here' cannot be imported"):
        objective_settings_from_table({"module": "no_such_module_here"}, where)
    with pytest.raises(ManifestError, match="module must be a string"):
        objective_settings_from_table({"module": 3}, where)
    with pytest.raises(ManifestError, match="unknown key 'w_effort'.*name the module"):
        objective_settings_from_table({"w_effort": 1.0}, where)
    name = objective_module()
    with pytest.raises(ManifestError, match="unknown key 'w_bogus'; expected one of") as info:
        objective_settings_from_table({"module": name, "w_bogus": 1.0}, where)
    assert "w_effort" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(ManifestError, match="w_effort must be >= 0"):
        objective_settings_from_table({"module": name, "w_effort": -1.0}, where)
    with pytest.raises(ValueError, match="unknown objective 'J_nope'"):
        ObjectiveSettings(weights={"J_nope": 1.0})
    for bad in ("effort", "J_", "J_tot_m1", "J_a-b"):
        with pytest.raises(ValueError, match="expected J_<short name>"):
            Objective(bad, "t", "1", lambda run: 0.0)


def test_a_problem_declares_objectives_for_its_manifests(objective_module, tmp_path):
    name = objective_module()
    folder = tmp_path / "toy_with_effort"
    folder.mkdir()
    (folder / "__init__.py").write_text(
        "import dataclasses\n"
        "from ccdmpc_problems.toys.battery_bus import PROBLEM as TOY\n"
        f"PROBLEM = dataclasses.replace(TOY, name='toy_with_effort', objectives_module={name!r})"
        "\n")
    manifest = tmp_path / "m.toml"
    manifest.write_text(f'[run]\nproblem = "{folder}"\ncycle = "{ROOT}/experiments/'
                        'toy_cycle.csv"\n\n[objectives]\nw_effort = 1.5\n')
    settings = load_simulation_manifest(manifest).objectives
    assert settings.modules == (name,) and settings.weights["J_effort"] == 1.5
    with pytest.raises(ProblemError, match="objectives_module must be a dotted module name"):
        Problem("p", "", battery_bus.build_system, battery_bus.control_spec,
                objectives_module=3)
