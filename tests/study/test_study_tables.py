"""``ccdmpc tables``: Tables 3-5 and the figures.

The values are checked on a store built here with known rows (best designs, reductions,
the Pareto set and the plotted data, each computed in the test without the report code);
the CLI test checks the wiring end to end on real toy studies.
"""

import csv as csvlib
import math
import sqlite3

import matplotlib.pyplot as plt
import pytest

from ccdmpc.cli import main
from ccdmpc.results.cells import reduction
from ccdmpc.results.tables import write_tables
from ccdmpc.study.store import Store
from ccdmpc_problems.hev import PROBLEM as HEV

PHI = {"dt_s": 1.0, "epsilon": 0.25, "tracking_weight": 100.0}
ALL = ["radiator_size", "dt_s", "epsilon", "tracking_weight"]
THERMAL = {"run": {"problem": "toys.thermal_loop"}, "algorithm": {"n_gen": 2}}
STUDIES = {
    "plant_only": {"variables": {"free": ["radiator_size"], "fixed": PHI}},
    "sequential": {"variables": {"free": ["dt_s", "epsilon", "tracking_weight"],
                                 "from_study": {"study": "plant_only"}}},
    "simultaneous": {"variables": {"free": ALL}},
    "pareto": {"variables": {"free": ALL}, "algorithm": {
        "name": "nsga2", "n_gen": 2, "objectives": ["J_st", "J_sc", "J_en", "J_size"]}},
    "pareto_2obj": {"variables": {"free": ALL}, "algorithm": {
        "name": "nsga2", "n_gen": 2, "objectives": ["J_st", "J_size"]}},
}


def test_reduction_wording_matches_table_5():
    assert reduction(13.1, 5.58) == "57.4% reduction"
    assert reduction(0.0, 0.0) == "0.00% reduction"
    assert reduction(0.0, 0.0752) == "∞ increase"
    assert reduction(1.0, 1.5) == "50.0% increase"


def test_tables_and_figures_from_the_store(manifest, tmp_path, capsys):
    store = tmp_path / "studies.sqlite"
    for name, changes in STUDIES.items():
        path = manifest({**THERMAL, "study": {"name": name}, **changes}, name=f"{name}.toml")
        assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 0
    out = tmp_path / "results"
    assert main(["tables", "--store", str(store), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    t3 = (out / "tables" / "table3.md").read_text()
    t4 = (out / "tables" / "table4.md").read_text()
    assert "Initial design (ours)" in t3 and "Initial design (paper)" in t3
    assert "| `radiator_size` |" in t3 and "| `dt_s` |" in t3 and "found in generation" in t3
    assert "Sequential CCD-MPC (ours)" in t4
    assert "not in the store" not in t3 + t4
    # the toy publishes no figures: every paper column is "-"
    j_st = next(line for line in t3.splitlines() if line.startswith("| J_st |"))
    assert j_st.split("|")[3].strip() == "-" and j_st.split("|")[5].strip() == "-"
    # the best plant-only design is the lowest J_tot_m4 among the study's ok members
    with sqlite3.connect(store) as db:
        lowest = db.execute("SELECT MIN(e.J_tot_m4) FROM study_members m JOIN evaluations e "
                            "ON e.key = m.key WHERE m.study = 'plant_only' AND "
                            "e.status = 'ok'").fetchone()[0]
    assert cells(t3, "J_tot (m = 4, minimized)")[2] == pytest.approx(lowest, rel=1e-3)
    for figure in ("fig7a_weighted_objectives.png", "fig7b_total_objective.png",
                   "pareto_front.png", "pareto_2obj_front.png"):
        assert (out / "figures" / figure).is_file() and figure in printed
    front = (out / "tables" / "pareto_2obj_front.csv").read_text().splitlines()
    assert front[0].startswith("radiator_size,dt_s,epsilon,tracking_weight,J_st")
    assert len(front) >= 2
    # no figure re-simulation stored yet: no Figs. 5-6
    assert not (out / "figures" / "fig5_initial_vs_plant.png").exists()
    # re-simulated best designs: trajectories as CSV, same numbers as stored
    assert main(["tables", "--store", str(store), "--out", str(out), "--trajectories"]) == 0
    printed = capsys.readouterr().out
    assert "note:" not in printed and "skipped" not in printed
    trajectories = {}
    for design in ("initial", "plant_only", "sequential", "simultaneous"):
        csv = (out / "trajectories" / design / "trajectories.csv").read_text()
        assert csv.startswith("time_s,reference,")
        trajectories[design] = csv.splitlines()
    # ccdmpc reruns stores the Figs. 5-6 re-simulations, once; tables draws them
    assert main(["reruns", "--store", str(store), "--tolerances", "1e-6", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "ran 4 figure re-simulations" in printed
    assert main(["reruns", "--store", str(store), "--tolerances", "1e-6", "--workers", "1"]) == 0
    assert "ran 0 figure re-simulations" in capsys.readouterr().out
    assert main(["tables", "--store", str(store), "--out", str(out)]) == 0
    for figure, pair in (("fig5_initial_vs_plant", ("initial", "plant_only")),
                         ("fig6_plant_vs_simultaneous", ("plant_only", "simultaneous"))):
        assert (out / "figures" / f"{figure}.png").is_file()
        rows = (out / "figures" / f"{figure}.csv").read_text().splitlines()
        header = rows[0].split(",")
        assert header[:4] == ["design", "time_s", "reference_mph", "speed_mph"]
        # the stored series are the re-simulated run's (each shown state at the last time,
        # against the full trajectory --trajectories wrote to about 9 digits)
        full = trajectories[pair[1]]
        names = full[0].split(",")
        last = rows[-1].split(",")
        match = next(line.split(",") for line in full[1:]
                     if float(line.split(",")[0]) == float(last[1]))
        for label in header[4:]:
            assert float(last[header.index(label)]) == pytest.approx(
                float(match[names.index(label)]), rel=1e-7, abs=1e-9)


def test_tables_without_studies_leave_columns_empty(manifest, tmp_path, capsys):
    store = tmp_path / "s.sqlite"
    path = manifest({**THERMAL, "study": {"name": "plant_only"},
                     **STUDIES["plant_only"]})
    assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 0
    assert main(["tables", "--store", str(store), "--out", str(tmp_path / "r")]) == 0
    t4 = (tmp_path / "r" / "tables" / "table4.md").read_text()
    assert "study `sequential` is not in the store" in t4
    assert not (tmp_path / "r" / "figures" / "pareto_front.png").exists()


@pytest.mark.parametrize("args, message", [
    (["--store", "nowhere.sqlite"], "store not found"),
])
def test_tables_bad_store(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["tables", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "nowhere.sqlite").exists()


def test_so_far_report_lists_every_stored_evaluation(manifest, tmp_path, capsys):
    store = tmp_path / "studies.sqlite"
    path = manifest({**THERMAL, "study": {"name": "plant_only"}, **STUDIES["plant_only"]},
                    name="plant_only.toml")
    assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 0
    out = tmp_path / "results"
    assert main(["tables", "--store", str(store), "--out", str(out),
                 "--so-far", "plant_only"]) == 0
    text = (out / "tables" / "plant_only_so_far.md").read_text()
    assert "# Study `plant_only`: the evaluations stored so far" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) >= 2
    ranked = [float(r.split("|")[-4]) for r in rows]  # J_tot_m4 column, best first
    assert ranked == sorted(ranked)
    assert "- Study size:" in text and "evaluations per hour" in text
    assert "Evaluation version `" in text


# -- a store with known rows ---------------------------------------------------------------

def raw_cells(table: str, label: str) -> list[str]:
    """The cells of the row ``label`` of a Markdown table, as text."""
    line = next(x for x in table.splitlines() if x.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")[1:]]


def cells(table: str, label: str) -> list:
    """The cells of the row ``label`` (the leading number as a float, a bracket after it
    dropped; "-" kept)."""
    out = []
    for cell in raw_cells(table, label):
        head = cell.split(" [")[0]
        try:
            out.append(float(head))
        except ValueError:
            out.append(cell)
    return out


def metrics(j_st, j_sc, j_en, j_size, m4, m1=None):
    return {"J_st": j_st, "J_sc": j_sc, "J_en": j_en, "J_size": j_size,
            "J_tot_m1": 0.5 * (j_st + j_sc + j_en + j_size) if m1 is None else m1,
            "J_tot_m4": m4, "mean_abs_speed_error_mph": 1.0}


#: study -> (algorithm, objectives, [generation: [(key, size, status, metrics)]])
KNOWN = {
    "plant_only": ("ga", ["J_tot_m4"], [
        [("a", 1.0, "ok", metrics(4.0, 0.0, 1.0, 3.0, 40.0)),
         ("b", 2.0, "ok", metrics(3.0, 0.5, 1.0, 2.0, 30.0)),
         ("c", 3.0, "failed", metrics(0.1, 0.0, 0.1, 0.1, 0.5))],   # failed: never best
        [("b", 2.0, "ok", metrics(3.0, 0.5, 1.0, 2.0, 30.0)),
         ("d", 4.0, "ok", metrics(2.0, 0.0, 1.5, 1.0, 12.0))]]),
    "sequential": ("ga", ["J_tot_m4"], [
        [("e", 4.0, "ok", metrics(1.5, 0.0, 1.5, 1.0, 9.0)),
         ("f", 4.0, "ok", metrics(1.8, 0.0, 1.4, 1.0, 11.0))]]),
    "simultaneous": ("ga", ["J_st"], [   # one objective: J_st ranks, not J_tot_m4
        [("g", 5.0, "ok", metrics(1.0, 0.2, 1.2, 2.0, 50.0)),
         ("h", 6.0, "ok", metrics(1.2, 0.0, 1.0, 0.5, 5.0))]]),
    "pareto_2obj": ("nsga2", ["J_st", "J_size"], [
        [("p1", 1.0, "ok", metrics(1.0, 0.0, 1.0, 5.0, 1.0)),
         ("p2", 2.0, "ok", metrics(2.0, 0.0, 1.0, 3.0, 1.0)),
         ("p3", 3.0, "ok", metrics(2.5, 0.0, 1.0, 3.5, 1.0)),    # dominated by p2
         ("p4", 4.0, "ok", metrics(4.0, 0.0, 1.0, 1.0, 1.0)),
         ("p5", 5.0, "ok", metrics(4.0, 0.0, 1.0, 2.0, 1.0))]]),  # dominated by p4
}


@pytest.fixture
def known_store(tmp_path):
    path = tmp_path / "known.sqlite"
    store = Store.open(path)
    for name, (algorithm, objectives, generations) in KNOWN.items():
        store.begin_study({"name": name, "problem": "toys.thermal_loop", "algorithm": algorithm,
                           "objectives": objectives, "definition": {}, "model_version": "m",
                           "code_version": "c", "settings_hash": "s", "manifest_path": "x",
                           "manifest_text": "[objectives]\nw_st = 0.25\n"}, resume=False)
        session = store.start_session(name, "serial", 1, False)
        for g, members in enumerate(generations, start=1):
            for key, size, status, m in members:
                store.add_evaluation(
                    key=key, problem="toys.thermal_loop", model_version="m", code_version="c",
                    settings_hash="s", design={"plant": {"radiator_size": size},
                                               "controller": {"dt_s": 1.0}},
                    payload={"status": status, "reason": "", "metrics": m}, study=name,
                    session=session)
            store.add_members(name, g, [key for key, *_ in members])
    store.close()
    return path


def by_key(key):
    return next(m for _, _, gens in KNOWN.values() for gen in gens for k, _, _, m in gen
                if k == key)


def test_tables_report_the_best_design_by_the_minimized_metric(known_store, tmp_path):
    write_tables(known_store, tmp_path / "r")
    t3 = (tmp_path / "r" / "tables" / "table3.md").read_text()
    t4 = (tmp_path / "r" / "tables" / "table4.md").read_text()
    # columns: initial ours, paper, plant-only ours, paper
    # initial = best of generation 1 (b: 30 < 40; c failed); plant_only = d, found in gen 2
    assert cells(t3, "J_tot (m = 4, minimized)")[0::2] == [30.0, 12.0]
    assert cells(t3, "`radiator_size`")[0::2] == [2.0, 4.0]
    assert cells(t3, "found in generation")[0::2] == [1.0, 2.0]
    for name in ("J_st", "J_sc", "J_en", "J_size", "J_tot (m = 1)"):
        metric = "J_tot_m1" if name.startswith("J_tot") else name
        assert cells(t3, name)[0::2] == [pytest.approx(by_key("b")[metric], rel=1e-3),
                                         pytest.approx(by_key("d")[metric], rel=1e-3)]
        assert cells(t3, name)[1::2] == ["-", "-"]  # the toy publishes nothing
    # sequential ranks by J_tot_m4 (e); simultaneous minimized J_st alone (g, not h)
    assert cells(t4, "`radiator_size`")[0::2] == [4.0, 5.0]
    assert cells(t4, "J_st")[0::2] == [1.5, 1.0]


def test_reduction_table_against_hand_computed_changes(known_store, tmp_path):
    write_tables(known_store, tmp_path / "r", reference=HEV.reference)
    t5 = (tmp_path / "r" / "tables" / "table5.md").read_text()
    initial = by_key("b")
    for role, key in (("Optimized plant", "d"), ("Sequential CCD-MPC", "e"),
                      ("Simultaneous CCD-MPC", "g")):
        row = next(x for x in t5.splitlines() if x.startswith(f"| {role} |"))
        found = [c.strip() for c in row.strip("|").split("|")[1:]]
        ours, paper = found[0::2], found[1::2]
        for cell, metric in zip(ours, ("J_st", "J_sc", "J_en", "J_size", "J_tot_m1"),
                                strict=True):
            a, b = initial[metric], by_key(key)[metric]
            if a == 0:
                assert cell == ("0.00% reduction" if b == 0 else "∞ increase") + (
                    " [reruns not run]")
                continue
            change = (a - b) / abs(a) * 100
            assert cell.endswith(" [reruns not run]")  # the store holds no rerun
            number, word = cell.removesuffix(" [reruns not run]").split("% ")
            assert float(number) == pytest.approx(abs(change), abs=0.05)
            assert word == ("reduction" if change >= 0 else "increase")
        # the paper's cells, in the Reference's column order
        role_key = {"Optimized plant": "plant_only", "Sequential CCD-MPC": "sequential",
                    "Simultaneous CCD-MPC": "simultaneous"}[role]
        assert paper == list(HEV.reference.reductions[role_key])


def test_pareto_csv_is_the_brute_force_non_dominated_set(known_store, tmp_path):
    write_tables(known_store, tmp_path / "r")
    with (tmp_path / "r" / "tables" / "pareto_2obj_front.csv").open() as handle:
        rows = list(csvlib.DictReader(handle))
    points = {k: (m["J_st"], m["J_size"]) for k, _, _, m in KNOWN["pareto_2obj"][2][0]}

    def dominated(p):
        return any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in points.values())

    assert {r["key"] for r in rows} == {k for k, p in points.items() if not dominated(p)}
    assert {r["key"] for r in rows} == {"p1", "p2", "p4"}
    for r in rows:
        assert (float(r["J_st"]), float(r["J_size"])) == points[r["key"]]


@pytest.fixture
def kept_figures(monkeypatch):
    """Figures the report code closes, kept open for the test to read their artists."""
    kept, close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    yield kept
    for fig in kept:
        close(fig)


def test_figures_plot_the_stored_values(known_store, tmp_path, kept_figures):
    write_tables(known_store, tmp_path / "r")
    figures = {f.texts[0].get_text() if f.texts else f.axes[0].get_title(): f
               for f in kept_figures}
    total = figures["Total objective of each design (Fig. 7b)"].axes[0]
    ours = next(c for c in total.containers if c.get_label() == "ours")
    expected = [by_key(k)["J_tot_m1"] for k in ("b", "d", "e", "g")]
    assert [bar.get_height() for bar in ours] == pytest.approx(expected)
    spider = next(f for title, f in figures.items() if title.startswith("Weighted")).axes[0]
    weights = (0.25, 0.5, 0.5, 0.5)  # the study manifest sets w_st = 0.25
    for line, key in zip(spider.get_lines(), ("b", "d", "e", "g"), strict=True):
        m = by_key(key)
        values = [w * m[n] for w, n in zip(weights, ("J_st", "J_sc", "J_en", "J_size"),
                                           strict=True)]
        assert list(line.get_ydata()) == pytest.approx([*values, values[0]])
    pareto = next(f for title, f in figures.items() if title.startswith("Pareto")).axes[0]
    front = next(c for c in pareto.collections if c.get_label() == "non-dominated")
    assert sorted(map(tuple, front.get_offsets().tolist())) == [(1.0, 5.0), (2.0, 3.0),
                                                                (4.0, 1.0)]
    assert not any(math.isnan(v) for v in expected)
