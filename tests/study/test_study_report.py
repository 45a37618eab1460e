"""``ccdmpc report STUDY``: the best design beside the initial one, from a hand-made store.

The store holds one GA study of two generations, a failed evaluation and reruns of two
designs; every expected cell below is written out from those hand-made values.
"""

import json
import sqlite3

import pytest

from ccdmpc.cli import main
from ccdmpc.results.study_report import write_study_report
from ccdmpc.study.store import Store


def metrics(j_tot_m4, j_st=1.0, mph=0.5):
    return {"J_st": j_st, "J_sc": 0.0, "J_en": 2.0, "J_size": 3.0, "J_tot_m1": 4.0,
            "J_tot_m4": j_tot_m4, "mean_abs_speed_error_mph": mph}


#: key -> (radiator size, dt_s, status, metrics)
EVALUATIONS = {"a": (2.0, 1.0, "ok", metrics(40.0, j_st=1.0)),
               "b": (3.0, 0.5, "ok", metrics(50.0)),
               "c": (1.0, 2.0, "ok", metrics(20.0, j_st=0.8, mph=0.4)),
               "d": (9.0, 1.0, "failed", {})}
GENERATIONS = [["a", "b"], ["a", "c", "d"]]
#: evaluation key -> [(tolerance, J_tot_m4)]
RERUNS = {"a": [(2e-6, 41.0)], "c": [(2e-6, 22.0), (3e-6, 19.0)]}
MANIFEST = '[run]\nproblem = "toys.thermal_loop"\ncycle = "udds"\n'


@pytest.fixture
def store_path(tmp_path):
    path = tmp_path / "s.sqlite"
    store = Store.open(path)
    definition = {"algorithm": {"name": "ga", "pop_size": 2, "n_gen": 2},
                  "free": ["radiator_size", "dt_s"]}
    store.begin_study({"name": "toy", "problem": "toys.thermal_loop", "algorithm": "ga",
                       "objectives": ["J_tot_m4"], "definition": definition,
                       "model_version": "m", "code_version": "c", "settings_hash": "s",
                       "manifest_path": "x", "manifest_text": MANIFEST}, resume=False)
    session = store.start_session("toy", "serial", 1, False)
    for key, (size, dt, status, values) in EVALUATIONS.items():
        store.add_evaluation(key=key, problem="toys.thermal_loop", model_version="m",
                             code_version="c", settings_hash="s",
                             design={"plant": {"radiator_size": size},
                                     "controller": {"dt_s": dt}},
                             payload={"status": status, "reason": "", "metrics": values},
                             study="toy", session=session)
    best = {1: ("a", 40.0), 2: ("c", 20.0)}
    for generation, keys in enumerate(GENERATIONS, start=1):
        store.add_members("toy", generation, keys)
        store.record_generation("toy", generation, 2 * generation, best[generation][0],
                                best[generation][1], [best[generation][0]], 1.0)
    store.close()
    db = sqlite3.connect(path)
    with db:
        for of_key, rows in RERUNS.items():
            for tolerance, value in rows:
                db.execute("INSERT INTO reruns VALUES (?, ?, 'toy', ?, ?, 'toy', 'm', 'c', 't',"
                           " '{}', 'ok', '', ?, 1.0, 'w', 'now')",
                           (f"{of_key}@{tolerance}", of_key, tolerance, tolerance,
                            json.dumps(metrics(value))))
    db.close()
    return path


def row(text: str, label: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip("|").split("|")[1:]]


def test_the_best_design_beside_the_initial_one(store_path, tmp_path):
    text = write_study_report(store_path, "toy", tmp_path / "r.md").read_text()
    # initial: best of generation 1 (a, 40); best: c (20), found in generation 2
    assert row(text, "radiator_size") == ["2", "1", "-50.0%"]
    assert row(text, "dt_s") == ["1", "2", "+100.0%"]
    assert row(text, "J_tot_m4") == ["40 [40, 41]", "20 [19, 22]", "50.0% reduction"]
    # the reruns carry J_st = 1 and 0.5 mph (metrics()' defaults)
    assert row(text, "J_st") == ["1 [1, 1]", "0.8 [0.8, 1]", "20.0% reduction"]
    assert row(text, "mean_abs_speed_error_mph") == ["0.5 [0.5, 0.5]", "0.4 [0.4, 0.5]",
                                                     "20.0% reduction"]
    assert row(text, "found in generation") == ["1", "2", ""]
    assert ("best < initial in `J_tot_m4`: holds, the ranges separate (best [19, 22], "
            "initial [40, 41])") in text
    assert "- Stored: 3 distinct designs evaluated, 1 failed." in text
    assert "over `udds`" in text
    assert row(text, "1") == ["2", "40"] and row(text, "2") == ["4", "20"]


def test_the_cli_writes_it_and_names_a_missing_study(store_path, tmp_path, capsys):
    out = tmp_path / "cli.md"
    assert main(["report", "toy", "--store", str(store_path), "--out", str(out)]) == 0
    assert out.read_text() == write_study_report(store_path, "toy",
                                                 tmp_path / "again.md").read_text()
    assert main(["report", "nope", "--store", str(store_path), "--out",
                 str(tmp_path / "x.md")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "study 'nope' is not in store" in error
    assert "(it holds: toy)" in error
    assert not (tmp_path / "x.md").exists()
