"""``ccdmpc tables``: Tables 3-5 and the figures from stored toy studies."""

import pytest

from ccdmpc.cli import main
from ccdmpc.results.cells import reduction
from ccdmpc.results.tables import write_tables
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
    t5 = (out / "tables" / "table5.md").read_text()
    assert "Initial design (ours)" in t3 and "Initial design (paper)" in t3
    assert "| `radiator_size` |" in t3 and "| `dt_s` |" in t3 and "found in generation" in t3
    assert "Sequential CCD-MPC (ours)" in t4
    assert "not in the store" not in t3 + t4
    # the toy publishes no figures: every paper column is "-"
    j_st = next(line for line in t3.splitlines() if line.startswith("| J_st |"))
    assert j_st.split("|")[3].strip() == "-" and j_st.split("|")[5].strip() == "-"
    assert "13.1" not in t3 and "57.4% reduction" not in t5
    for figure in ("fig7a_weighted_objectives.png", "fig7b_total_objective.png",
                   "pareto_front.png", "pareto_2obj_front.png"):
        assert (out / "figures" / figure).stat().st_size > 5000, figure
        assert figure in printed
    front = (out / "tables" / "pareto_2obj_front.csv").read_text().splitlines()
    assert front[0].startswith("radiator_size,dt_s,epsilon,tracking_weight,J_st")
    assert len(front) >= 2
    # with the HEV's published figures beside the toy's numbers
    paper = tmp_path / "with_paper"
    write_tables(store, paper, reference=HEV.reference)
    t3 = (paper / "tables" / "table3.md").read_text()
    t4 = (paper / "tables" / "table4.md").read_text()
    t5 = (paper / "tables" / "table5.md").read_text()
    assert "| J_st |" in t3 and "13.1" in t3 and "10.7" in t3 and "9.1" in t3
    assert "phi1 `dt_s`" in t3 and "`radiator_size`" in t3
    assert "6.32" in t4 and "0.0752" in t4
    assert "57.4% reduction" in t5 and "∞ increase" in t5
    # re-simulated best designs: trajectories as CSV and Figs. 5-6, same numbers as stored
    assert main(["tables", "--store", str(store), "--out", str(out), "--trajectories"]) == 0
    printed = capsys.readouterr().out
    assert "note:" not in printed and "skipped" not in printed
    for design in ("initial", "plant_only", "sequential", "simultaneous"):
        csv = (out / "trajectories" / design / "trajectories.csv").read_text()
        assert csv.startswith("time_s,reference,")
    for figure in ("fig5_initial_vs_plant.png", "fig6_plant_vs_simultaneous.png"):
        assert (out / "figures" / figure).stat().st_size > 5000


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
