"""``ccdmpc cross-evaluate`` and the cross-evaluation report (``results/robust.md``).

Real toy studies (thermal loop, 4 s) stand in for the HEV's: three on a short cycle named
``udds`` and a robust one over it and two more short cycles named ``hwfet`` and ``us06``
(CSV files, the manifests' own mechanism). The best designs are found here with sqlite3;
the runs are checked against ``ccdmpc simulate`` of simulation manifests written here, and
the report's numbers against the rows read with sqlite3.
"""

import hashlib
import json
import shutil
import sqlite3
import tomllib
from types import SimpleNamespace

import pytest
from study_helpers import BASE, TOY_CYCLE, merge, table_counts, to_toml

import ccdmpc.study.worker as worker
from ccdmpc.cli import main
from ccdmpc.results.cross_report import write_cross_report
from ccdmpc.study import versions
from ccdmpc.study.cross_evaluation import plan_cross_evaluation, run_cross_evaluation
from ccdmpc.study.store_export import export_store, import_store
from ccdmpc.study.study_manifest import load_study_manifest

PHI = {"dt_s": 1.0, "epsilon": 0.25, "tracking_weight": 100.0}
ALL = ["radiator_size", "dt_s", "epsilon", "tracking_weight"]
CYCLES = {"udds": TOY_CYCLE.read_text(),
          "hwfet": "time_s,speed_mps\n0,0\n4,25\n40,25\n",
          "us06": "time_s,speed_mps\n0,0\n2,15\n4,30\n8,5\n40,30\n"}
STUDIES = ("plant_only", "sequential", "simultaneous", "robust")
STOP = 5  # closed loops simulated before the first run is killed


def study_changes(folder) -> dict:
    paths = {name: str(folder / f"{name}.csv") for name in CYCLES}
    return {
        "plant_only": {"variables": {"free": ["radiator_size"], "fixed": PHI},
                       "algorithm": {"n_gen": 2}},
        "sequential": {"variables": {"free": ["dt_s", "epsilon", "tracking_weight"],
                                     "from_study": {"study": "plant_only"}}},
        "simultaneous": {"variables": {"free": ALL}},
        "robust": {"variables": {"free": ALL}, "algorithm": {"seed": 8},
                   "run": {"cycle": None, "cycles": {p: 1.0 for p in paths.values()}}},
        "other_cut": {"variables": {"free": ALL}, "run": {"until_s": 3.0}},
    }


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """The folder with the cycles and manifests, and a store of the five toy studies."""
    folder = tmp_path_factory.mktemp("cross")
    for name, text in CYCLES.items():
        (folder / f"{name}.csv").write_text(text)
    store = folder / "studies.sqlite"
    for name, changes in study_changes(folder).items():
        base = merge(BASE, {"run": {"problem": "toys.thermal_loop",
                                    "cycle": str(folder / "udds.csv")},
                            "algorithm": {"n_gen": 1}, "study": {"name": name}})
        path = folder / f"{name}.toml"
        path.write_text(to_toml(merge(base, changes)))
        assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 0
    return SimpleNamespace(folder=folder, store=store,
                           cycles=[str(folder / f"{n}.csv") for n in CYCLES])


def rows(store, sql, params=()):
    db = sqlite3.connect(f"{store.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return db.execute(sql, params).fetchall()
    finally:
        db.close()


def best(store, study) -> tuple[str, dict]:
    """(key, design) of the lowest J_tot_m4 among the study's ok members."""
    key, design = rows(store, "SELECT e.key, e.design FROM study_members m JOIN evaluations e "
                              "ON e.key = m.key WHERE m.study = ? AND e.status = 'ok' "
                              "ORDER BY e.J_tot_m4 LIMIT 1", (study,))[0]
    return key, json.loads(design)


def cross_metrics(store, study, cycle, rtol) -> dict:
    (metrics,) = rows(store, "SELECT metrics FROM cross_evaluations WHERE of_key = ? AND "
                             "cycle = ? AND rtol = ?", (best(store, study)[0], cycle, rtol))[0]
    return json.loads(metrics)


@pytest.fixture(scope="module")
def evaluated(studies, tmp_path_factory):
    """A copy of the store cross-evaluated in two goes: killed after STOP closed loops,
    then resumed by the CLI; what each go planned, stored and ran."""
    store = tmp_path_factory.mktemp("evaluated") / "studies.sqlite"
    shutil.copy(studies.store, store)
    real, out = worker.evaluate_design, SimpleNamespace(store=store)
    out.plan = plan_cross_evaluation(store, STUDIES, studies.cycles)
    with pytest.MonkeyPatch.context() as patch:
        calls = []

        def stopping(*args, **kwargs):
            if len(calls) == STOP:
                raise KeyboardInterrupt
            calls.append(1)
            return real(*args, **kwargs)

        patch.setattr(worker, "evaluate_design", stopping)
        with pytest.raises(KeyboardInterrupt):
            run_cross_evaluation(out.plan, workers=1, log=lambda _: None)
        out.after_kill = rows(store, "SELECT of_key, key, source FROM cross_evaluations")
        out.resumed = plan_cross_evaluation(store, STUDIES, studies.cycles)
        ran = []
        patch.setattr(worker, "evaluate_design", lambda *a, **k: ran.append(1) or real(*a, **k))
        assert main(["cross-evaluate", "--store", str(store), "--cycles", *studies.cycles,
                     "--workers", "1"]) == 0
        out.resumed_runs = len(ran)
        assert main(["cross-evaluate", "--store", str(store), "--cycles", *studies.cycles,
                     "--workers", "1"]) == 0
        out.third_runs = len(ran) - out.resumed_runs
    return out


def test_a_killed_cross_evaluation_resumes_without_redoing_runs(evaluated):
    plan, resumed = evaluated.plan, evaluated.resumed
    assert len(plan.runs) == len({(r.of_key, r.key) for r in plan.runs}) == 4 * 3 * 5
    assert sorted(r.rtol for r in plan.runs if r.cycle == "hwfet") == sorted(
        [1e-5, 2e-6, 3e-6, 5e-6, 7e-6] * 4)
    copies = {(r.of_key, r.key) for r in plan.runs if r.source}
    # the studies on udds ran their own design on it at their own tolerance: copied
    assert {(r.study, r.cycle, r.rtol) for r in plan.runs if r.source} >= {
        ("plant_only", "udds", 1e-5), ("simultaneous", "udds", 1e-5)}
    killed = {(o, k) for o, k, _ in evaluated.after_kill}
    assert copies <= killed
    assert len({k for _, k, source in evaluated.after_kill if source == "simulated"}) == STOP
    assert {(r.of_key, r.key) for r in resumed.runs if r.stored} == killed
    to_simulate = {r.key for r in resumed.todo if not r.source}
    assert evaluated.resumed_runs == len(to_simulate) and evaluated.third_runs == 0
    stored = rows(evaluated.store, "SELECT of_key, key FROM cross_evaluations")
    assert sorted(stored) == sorted((r.of_key, r.key) for r in plan.runs)


def test_every_run_is_keyed_like_an_evaluation_of_its_one_cycle_manifest(studies, evaluated):
    store = evaluated.store
    key, design = best(store, "robust")
    (version,) = rows(store, "SELECT code_version FROM evaluations WHERE key = ?", (key,))[0]
    found = rows(store, "SELECT key, model_version, code_version, settings_hash, study, "
                        "source FROM cross_evaluations WHERE of_key = ? AND cycle = 'hwfet' "
                        "AND rtol = 3e-6", (key,))
    ((run_key, model, code, settings, study, source),) = found
    assert (code, study, source) == (version, "robust", "simulated")
    text = (studies.folder / "simultaneous.toml").read_text()   # one cycle, as robust's
    one = studies.folder / "one_cycle.toml"
    one.write_text(text.replace("udds.csv", "hwfet.csv").replace(
        'name = "simultaneous"', 'name = "one"') + "[plant]\nrtol = 3e-6\natol = 3e-6\n")
    assert settings == load_study_manifest(one).settings_hash()
    assert run_key == versions.evaluation_key(model, code, settings, design["plant"],
                                              design["controller"])
    # a copied run holds exactly the figures of the stored row of its key
    (of_key, copied, metrics), = rows(store, "SELECT of_key, key, metrics FROM "
                                             "cross_evaluations WHERE study = 'simultaneous' "
                                             "AND cycle = 'udds' AND study_tolerance = 1")
    assert copied == of_key
    assert json.loads(metrics) == json.loads(rows(store, "SELECT metrics FROM evaluations "
                                                         "WHERE key = ?", (of_key,))[0][0])


def test_the_reruns_stored_are_copied_not_simulated_again(studies, tmp_path):
    store = tmp_path / "with_reruns.sqlite"
    shutil.copy(studies.store, store)
    assert main(["reruns", "--store", str(store), "--workers", "1", "--tolerances",
                 "2e-6"]) == 0
    plan = plan_cross_evaluation(store, STUDIES, studies.cycles, tolerances=(2e-6,))
    sources = {(r.study, r.cycle, r.rtol): r.source for r in plan.runs}
    for study in ("plant_only", "sequential", "simultaneous"):
        assert sources[(study, "udds", 1e-5)] == "evaluations"
        assert sources[(study, "udds", 2e-6)] == "reruns"
        assert sources[(study, "hwfet", 2e-6)] == ""
    assert len(plan.runs) == 4 * 3 * 2


def simulate(folder, tmp_path, design, cycle, tolerance=None) -> dict:
    """``ccdmpc simulate`` of ``design`` on ``cycle`` (4 s) at ``tolerance``: its metrics."""
    table = {"run": {"problem": "toys.thermal_loop", "cycle": str(folder / f"{cycle}.csv"),
                     "until_s": 4.0}, "design": design["plant"],
             "controller": design["controller"]}
    if tolerance is not None:
        table["plant"] = {"rtol": tolerance, "atol": tolerance}
    path = tmp_path / f"{cycle}_{tolerance}.toml"
    path.write_text(to_toml(table))
    out = tmp_path / path.stem
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 0
    return json.loads((out / "metrics.json").read_text())


def table_row(report: str, cycle: str, title: str) -> list[str]:
    section = report.split(f"\n## {cycle}\n")[1].split("\n## ")[0]
    line = next(x for x in section.splitlines() if x.startswith(f"| {title} |"))
    return [c.strip() for c in line.split("|")[1:-1]]


def test_reported_values_equal_independent_simulations(studies, evaluated, tmp_path):
    out = tmp_path / "results"
    write_cross_report(evaluated.store, out)
    report = (out / "robust.md").read_text()
    robust = simulate(studies.folder, tmp_path, best(evaluated.store, "robust")[1], "hwfet")
    cells = table_row(report, "hwfet", "Robust CCD-MPC")
    assert cells[2].startswith(f"{robust['J_st']:.3g} [") and cells[4].startswith(
        f"{robust['J_en']:.3g} [")
    stored = cross_metrics(evaluated.store, "robust", "hwfet", 1e-5)
    for name in ("J_st", "J_en", "J_tot_m4", "mean_abs_speed_error_mph", "plant_steps"):
        assert stored[name] == pytest.approx(robust[name], rel=1e-12, abs=1e-15), name
    sim = simulate(studies.folder, tmp_path, best(evaluated.store, "simultaneous")[1],
                   "us06", 7e-6)
    rerun = cross_metrics(evaluated.store, "simultaneous", "us06", 7e-6)
    assert rerun["J_st"] == pytest.approx(sim["J_st"], rel=1e-12, abs=1e-15)
    values = [json.loads(m)["J_st"] for (m,) in rows(
        evaluated.store, "SELECT metrics FROM cross_evaluations WHERE of_key = ? AND cycle = "
                         "'us06'", (best(evaluated.store, "simultaneous")[0],))]
    assert len(values) == 5
    assert table_row(report, "us06", "Simultaneous CCD-MPC")[2].endswith(
        f"[{min(values):.3g}, {max(values):.3g}]")


def test_the_statements_carry_the_numbers_of_the_store(evaluated, tmp_path):
    write_cross_report(evaluated.store, tmp_path)
    report = (tmp_path / "robust.md").read_text()
    store, metric = evaluated.store, "J_tot_m4"
    for cycle, (worse, better, verbs) in {
            "hwfet": ("simultaneous", "robust", ("loses", "gains")),
            "us06": ("simultaneous", "robust", ("loses", "gains")),
            "udds": ("robust", "simultaneous", ("gives up", "gains"))}.items():
        def values(study, cycle=cycle):
            return {rtol: json.loads(m)[metric] for rtol, m in rows(
                store, "SELECT rtol, metrics FROM cross_evaluations WHERE of_key = ? AND "
                       "cycle = ?", (best(store, study)[0], cycle))}
        w, b = values(worse), values(better)
        change = (w[1e-5] - b[1e-5]) / abs(b[1e-5]) * 100
        verb = verbs[0] if change >= 0 else verbs[1]
        (line,) = [x for x in report.splitlines() if x.startswith(f"- On {cycle},")]
        assert f" {verb} {abs(change):.1f} % in J_tot (m = 4) against " in line
        if max(b.values()) < min(w.values()):
            assert "the ranges separate: the" in line
        elif min(b.values()) > max(w.values()):
            assert "the ranges separate the other way" in line
        else:
            assert "the ranges overlap" in line
    assert report.index("- On hwfet,") < report.index("- On udds,")  # the home cycle last


def hand_score(store, folder, study) -> dict[float, dict[str, float]]:
    """Tolerance -> the design's score over the robust study's cycles, by hand from the
    rows read with sqlite3: the mean of J_st, J_sc, J_en over the three equally weighted
    cycles, J_size its own, J_tot_m4 = sum_i w_i J_i^4 with the manifest's w_i (0.5 each
    by default)."""
    table = tomllib.loads((folder / "robust.toml").read_text()).get("objectives", {})
    w = {n: table.get(f"w_{n[2:]}", 0.5) for n in ("J_st", "J_sc", "J_en", "J_size")}
    by = {}
    for cycle, rtol, metrics in rows(store, "SELECT cycle, rtol, metrics FROM "
                                     "cross_evaluations WHERE of_key = ? AND status = 'ok'",
                                     (best(store, study)[0],)):
        by.setdefault(rtol, {})[cycle] = json.loads(metrics)
    out = {}
    for rtol, cycles in by.items():
        if set(cycles) != set(CYCLES):
            continue
        j = {n: sum(cycles[c][n] for c in CYCLES) / 3 for n in ("J_st", "J_sc", "J_en")}
        j["J_size"] = cycles["udds"]["J_size"]
        j["J_tot_m4"] = sum(w[n] * j[n] ** 4 for n in w)
        out[rtol] = j
    return out


def test_the_scores_over_the_robust_cycles_equal_a_hand_computation(studies, evaluated,
                                                                      tmp_path):
    write_cross_report(evaluated.store, tmp_path)
    report = (tmp_path / "robust.md").read_text()
    section = "Scored over the robust study's cycles"

    def fmt(v):
        return "0" if v == 0 else f"{v:.3g}"

    scores = {}
    for study, title in zip(STUDIES, ("Optimized plant", "Sequential CCD-MPC",
                                      "Simultaneous CCD-MPC", "Robust CCD-MPC"), strict=True):
        scores[study] = hand_score(evaluated.store, studies.folder, study)
        assert len(scores[study]) == 5  # every tolerance ran on every cycle
        cells = table_row(report, section, title)[2:]
        for cell, name in zip(cells, ("J_st", "J_sc", "J_en", "J_size", "J_tot_m4"),
                              strict=True):
            values = [s[name] for s in scores[study].values()]
            assert cell == (f"{fmt(scores[study][1e-5][name])} [{fmt(min(values))}, "
                            f"{fmt(max(values))}]"), (study, name)
    (stored,) = rows(evaluated.store, "SELECT J_tot_m4 FROM evaluations WHERE key = ?",
                     (best(evaluated.store, "robust")[0],))[0]
    assert scores["robust"][1e-5]["J_tot_m4"] == pytest.approx(stored, rel=1e-9)
    robust = scores["robust"][1e-5]["J_tot_m4"]
    for study, title in zip(STUDIES[:3], ("Optimized plant", "Sequential CCD-MPC",
                                          "Simultaneous CCD-MPC"), strict=True):
        change = (scores[study][1e-5]["J_tot_m4"] - robust) / abs(robust) * 100
        (line,) = [x for x in report.splitlines()
                   if x.startswith("- On udds + hwfet + us06 together, "
                                   f"{title} (`{study}`) ")]
        verb = "loses" if change >= 0 else "gains"
        assert f" {verb} {abs(change):.1f} % in J_tot (m = 4) against the robust" in line


def test_the_report_reproduces_exactly_and_only_reads_the_store(evaluated, tmp_path, capsys):
    digest = hashlib.sha256(evaluated.store.read_bytes()).hexdigest()
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["tables", "--store", str(evaluated.store), "--out", str(out)]) == 0
        assert f"wrote {out / 'robust.md'}" in capsys.readouterr().out
    for name in ("robust.md", "figures/robust_cross.png"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    assert hashlib.sha256(evaluated.store.read_bytes()).hexdigest() == digest
    report = (outs[0] / "robust.md").read_text()
    assert "60 runs stored of 60" in report and "cut at 4 s" in report
    assert "| not run |" not in report and "[reruns not run]" not in report


def test_runs_of_another_evaluation_version_are_never_read(evaluated, tmp_path):
    store = tmp_path / "stale.sqlite"
    shutil.copy(evaluated.store, store)
    db = sqlite3.connect(store)
    with db:
        db.execute("UPDATE cross_evaluations SET code_version = '9+old' WHERE cycle = 'us06'")
    db.close()
    write_cross_report(store, tmp_path)
    report = (tmp_path / "robust.md").read_text()
    assert table_row(report, "us06", "Robust CCD-MPC")[2] == "not run"
    assert table_row(report, "hwfet", "Robust CCD-MPC")[2] != "not run"
    assert "- On us06: not run" in report


def test_the_export_carries_the_cross_evaluation(evaluated, tmp_path):
    export, rebuilt = tmp_path / "s.jsonl", tmp_path / "rebuilt.sqlite"
    export_store(evaluated.store, export)
    import_store(export, rebuilt)
    sql = "SELECT * FROM cross_evaluations ORDER BY of_key, key"
    assert rows(rebuilt, sql) == rows(evaluated.store, sql) and len(rows(rebuilt, sql)) == 60


def test_tables_without_the_robust_study_or_its_runs_say_not_run(studies, tmp_path, capsys):
    out = tmp_path / "none"
    assert main(["tables", "--store", str(studies.store), "--out", str(out), "--robust",
                 "absent"]) == 0
    assert (f"{out / 'robust.md'}: not run (study 'absent' is not in the store)"
            in capsys.readouterr().out)
    assert not (out / "robust.md").exists()
    out = tmp_path / "studies_only"
    assert main(["tables", "--store", str(studies.store), "--out", str(out)]) == 0
    report = (out / "robust.md").read_text()
    assert "No cross-evaluation run of these designs is stored" in report
    assert "- On hwfet: not run" in report and (out / "figures" / "robust_cross.png").exists()


def test_the_udds_designs_runs_are_reported_before_the_robust_study(evaluated, tmp_path,
                                                                     capsys):
    out = tmp_path / "no_robust"
    assert main(["tables", "--store", str(evaluated.store), "--out", str(out), "--robust",
                 "absent"]) == 0
    report = (out / "robust.md").read_text()
    assert "- Not computed: study `absent` is not in the store." in report
    plant = next(line for line in report.split("## udds")[1].splitlines()
                 if line.startswith("| Optimized plant |"))
    assert "not run" not in plant and "[" in plant  # its runs, with their reruns' range


def spoiled(studies, tmp_path, sql: str):
    store = tmp_path / "spoiled.sqlite"
    shutil.copy(studies.store, store)
    db = sqlite3.connect(store)
    with db:
        db.execute(sql)
    db.close()
    return store


@pytest.mark.parametrize("change, arguments, expected", [
    (None, ["--studies", "plant_only", "nope"], "study 'nope' is not in the store"),
    ("UPDATE studies SET status = 'running' WHERE name = 'robust'", [],
     "study 'robust' is not finished"),
    ("UPDATE evaluations SET status = 'failed' WHERE key IN (SELECT key FROM study_members "
     "WHERE study = 'simultaneous')", ["--studies", "simultaneous"],
     "study 'simultaneous' has no successful evaluation"),
    (None, ["--studies", "simultaneous", "other_cut"], "ran with other until_s settings"),
    (None, ["--studies", "robust", "robust"], "study 'robust' is named twice"),
    (None, ["--cycles", "gone.csv"], "drive-cycle file not found"),
    (None, ["--workers", "0"], "--workers must be >= 1"),
])
def test_bad_input_is_one_line_and_exit_2(studies, tmp_path, capsys, change, arguments,
                                          expected):
    store = spoiled(studies, tmp_path, change) if change else studies.store
    counts = table_counts(store)
    cycles = [] if "--cycles" in arguments else ["--cycles", *studies.cycles]
    assert main(["cross-evaluate", "--store", str(store), *cycles, *arguments]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ccdmpc: error: ") and expected in err and err.count("\n") == 1
    assert table_counts(store) == counts


def test_a_missing_store_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["cross-evaluate", "--store", str(tmp_path / "none.sqlite")]) == 2
    err = capsys.readouterr().err
    assert "store not found" in err and err.count("\n") == 1
    assert not (tmp_path / "none.sqlite").exists()
