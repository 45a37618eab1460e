"""``ccdmpc explore``: Pareto front, compromise choice (Eq. 4), figures, re-simulation, errors.

The front and the compromise are checked against oracles written here: a brute-force
dominance check over the store's rows (read with sqlite3, not through ccdmpc) and Eq. (4),
``J_tot = sum_i w_i J_i^m``, evaluated on the values of front.csv.
"""

import csv
import json
import shutil
import sqlite3
from pathlib import Path

import matplotlib.image
import pytest
from study_helpers import BASE, ROOT, merge, to_toml

from ccdmpc.cli import main

SHORT_STORE = ROOT / "results" / "studies_short.sqlite"
SHORT = "pareto_2obj_short"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FREE = ["radiator_size", "dt_s", "epsilon", "tracking_weight"]
TOY = {"run": {"problem": "toys.thermal_loop"}, "variables": {"free": FREE}}
TOY_STUDIES = {
    "front2": {"algorithm": {"name": "nsga2", "pop_size": 6, "n_gen": 2,
                             "objectives": ["J_st", "J_size"]}},
    "front4": {"algorithm": {"name": "nsga2", "pop_size": 6, "n_gen": 2,
                             "objectives": ["J_st", "J_sc", "J_en", "J_size"]}},
    "single": {"algorithm": {"n_gen": 1}},
    "gone": {"algorithm": {"name": "nsga2", "pop_size": 4, "n_gen": 1,
                           "objectives": ["J_st", "J_size"]}},
    # another evaluation: the closed loop stops at 2 s instead of 4 s
    "shorter": {"algorithm": {"n_gen": 1},
                "run": {"problem": "toys.thermal_loop", "until_s": 2.0}},
}


@pytest.fixture(scope="module")
def short_store(tmp_path_factory):
    """A copy of the committed short-study store (real HEV, 36 NSGA-II evaluations)."""
    copy = tmp_path_factory.mktemp("short") / "studies_short.sqlite"
    shutil.copy(SHORT_STORE, copy)
    return copy


@pytest.fixture(scope="module")
def toy_store(tmp_path_factory):
    """A store with toy NSGA-II studies (2 and 4 objectives), a GA study and one whose
    manifest was deleted after it ran."""
    folder = tmp_path_factory.mktemp("toy")
    store = folder / "store.sqlite"
    for name, changes in TOY_STUDIES.items():
        path = folder / f"{name}.toml"
        path.write_text(to_toml(merge(BASE, {**TOY, "study": {"name": name}, **changes})))
        assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 0
    (folder / "gone.toml").unlink()
    return store


def stored_ok(store: Path, study: str, objectives) -> dict:
    """key -> (objective values, design) of the study's successful evaluations (sqlite3)."""
    db = sqlite3.connect(f"{store.resolve().as_uri()}?mode=ro", uri=True)
    try:
        rows = db.execute(
            f"SELECT DISTINCT e.key, e.design, {', '.join('e.' + o for o in objectives)} "
            "FROM study_members m JOIN evaluations e ON e.key = m.key "
            "WHERE m.study = ? AND e.status = 'ok'", (study,)).fetchall()
    finally:
        db.close()
    return {key: (tuple(values), json.loads(design)) for key, design, *values in rows}


def brute_force_front(points: dict) -> set:
    """Keys of the points no other point dominates (minimization)."""
    def dominates(a, b):
        return all(x <= y for x, y in zip(a, b, strict=True)) and a != b

    values = {k: v for k, (v, _) in points.items()}
    return {k for k, p in values.items()
            if not any(dominates(q, p) for j, q in values.items() if j != k)}


def explore(store, study, out, *extra) -> int:
    return main(["explore", study, "--store", str(store), "--out", str(out), *extra])


def read_front(out: Path) -> list[dict]:
    with (out / "front.csv").open() as handle:
        return list(csv.DictReader(handle))


def eq4(row: dict, weights: dict, m: int) -> float:
    return sum(w * float(row[name]) ** m for name, w in weights.items())


def assert_valid_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 0 and image.shape[1] > 0, path


@pytest.mark.parametrize("study, objectives", [
    ("front2", ("J_st", "J_size")), ("front4", ("J_st", "J_sc", "J_en", "J_size"))])
def test_front_csv_is_exactly_the_nondominated_set_of_a_toy_study(toy_store, tmp_path, study,
                                                                   objectives, capsys):
    assert explore(toy_store, study, tmp_path) == 0
    points = stored_ok(toy_store, study, objectives)
    rows = read_front(tmp_path)
    assert {r["key"] for r in rows} == brute_force_front(points)
    assert len(rows) == len({r["key"] for r in rows})
    assert [int(r["index"]) for r in rows] == list(range(len(rows)))
    for r in rows:
        values, design = points[r["key"]]
        assert tuple(float(r[o]) for o in objectives) == values
        for name, value in {**design["plant"], **design["controller"]}.items():
            assert float(r[name]) == value
    assert f"{len(rows)} non-dominated of {len(points)} successful" in capsys.readouterr().out


def test_front_of_the_committed_short_study(short_store, tmp_path):
    assert explore(short_store, SHORT, tmp_path) == 0
    points = stored_ok(short_store, SHORT, ("J_st", "J_size"))
    rows = read_front(tmp_path)
    expected = brute_force_front(points)
    assert {r["key"] for r in rows} == expected
    assert 1 < len(expected) < len(points)  # a real trade-off with dominated designs
    for name in ("front_pairs.png", "front_parallel.png"):
        assert_valid_png(tmp_path / name)


@pytest.mark.parametrize("weights, m", [
    (None, 4), (["1000,0.001"], 1), (["0.001", "1000"], 1), (["1", "2"], 2),
    (["200", "0.01"], 4), (["0", "1"], 3)])
def test_compromise_minimizes_eq4_on_the_front(short_store, tmp_path, weights, m):
    args = ["--m", str(m)] + (["--weights", *weights] if weights else [])
    assert explore(short_store, SHORT, tmp_path, *args) == 0
    rows = read_front(tmp_path)
    values = ([float(v) for w in weights for v in w.split(",")] if weights
              else [0.5, 0.5])  # the manifest's w_st and w_size
    w = dict(zip(("J_st", "J_size"), values, strict=True))
    totals = [eq4(r, w, m) for r in rows]
    best = min(range(len(rows)), key=lambda k: (totals[k], k))
    choice = json.loads((tmp_path / "compromise.json").read_text())
    assert choice["index"] == best and choice["key"] == rows[best]["key"]
    assert choice["J_tot"] == pytest.approx(totals[best], rel=1e-12)
    assert choice["weights"] == w and choice["m"] == m
    assert choice["objectives"] == {o: float(rows[best][o]) for o in ("J_st", "J_size")}
    design = {**choice["design"]["plant"], **choice["design"]["controller"]}
    assert design and all(float(rows[best][n]) == v for n, v in design.items())


def test_the_tables_write_what_explore_writes_with_its_defaults(short_store, tmp_path):
    """``ccdmpc tables`` explores each NSGA-II study: its front and the compromise for the
    manifest's weights with m = 4, both checked against a brute force on the store."""
    out = tmp_path / "r"
    assert main(["tables", "--store", str(short_store), "--out", str(out),
                 "--pareto-2obj", SHORT]) == 0
    folder = out / "explore" / SHORT
    rows = read_front(folder)
    assert {r["key"] for r in rows} == brute_force_front(
        stored_ok(short_store, SHORT, ("J_st", "J_size")))
    w = {"J_st": 0.5, "J_size": 0.5}  # the manifest's w_st and w_size
    best = min(range(len(rows)), key=lambda k: (eq4(rows[k], w, 4), k))
    choice = json.loads((folder / "compromise.json").read_text())
    assert choice["index"] == best and choice["m"] == 4 and choice["weights"] == w
    for name in ("front_pairs.png", "front_parallel.png"):
        assert_valid_png(folder / name)


SHORT_GA = ("plant_only_short", "sequential_short", "simultaneous_short")


def test_a_pooled_front_is_the_nondominated_set_of_every_pooled_study(short_store, tmp_path):
    """The GA studies' designs compete for the front: brute force over the union of the
    four studies' successful evaluations, each member named by the first study holding it."""
    assert explore(short_store, SHORT, tmp_path, "--pool", *SHORT_GA) == 0
    points, first = {}, {}
    for study in (SHORT, *SHORT_GA):
        for key, point in stored_ok(short_store, study, ("J_st", "J_size")).items():
            points.setdefault(key, point)
            first.setdefault(key, study)
    rows = read_front(tmp_path)
    assert {r["key"] for r in rows} == brute_force_front(points)
    assert {r["study"] for r in rows} - {SHORT}  # the GA studies reach the front here
    assert all(r["study"] == first[r["key"]] for r in rows)
    choice = json.loads((tmp_path / "compromise.json").read_text())
    assert choice["pool"] == list(SHORT_GA)
    assert choice["from_study"] == rows[choice["index"]]["study"]
    alone = tmp_path / "alone"
    assert explore(short_store, SHORT, alone) == 0
    assert "study" not in read_front(alone)[0]  # a front of one study keeps its columns


def test_weights_move_the_compromise_along_the_front(short_store, tmp_path):
    chosen = set()
    for k, weights in enumerate(("1000,0.001", "0.001,1000", "0.5,0.5")):
        out = tmp_path / str(k)
        assert explore(short_store, SHORT, out, "--weights", weights, "--m", "1") == 0
        chosen.add(json.loads((out / "compromise.json").read_text())["index"])
    assert len(chosen) >= 2  # the oracle test above is not trivially satisfied


def test_equal_weights_and_m4_over_all_four_objectives_reproduce_stored_j_tot(toy_store,
                                                                             tmp_path):
    assert explore(toy_store, "front4", tmp_path) == 0
    choice = json.loads((tmp_path / "compromise.json").read_text())
    rows = read_front(tmp_path)
    assert choice["weights"] == {o: 0.5 for o in ("J_st", "J_sc", "J_en", "J_size")}
    for row, total in zip(rows, choice["J_tot_by_index"], strict=True):
        assert total == pytest.approx(float(row["J_tot_m4"]), rel=1e-12)


def test_resimulate_a_front_row_writes_its_trajectory_figure(toy_store, tmp_path, capsys):
    assert explore(toy_store, "front2", tmp_path, "--resimulate", "0") == 0
    printed = capsys.readouterr().out
    assert "re-simulated objectives equal the stored ones" in printed
    folder = tmp_path / "resimulated_0"
    metrics = json.loads((folder / "metrics.json").read_text())
    row = read_front(tmp_path)[0]
    assert metrics["status"] == "ok"
    assert (metrics["J_st"], metrics["J_size"]) == (float(row["J_st"]), float(row["J_size"]))
    assert (folder / "trajectories.csv").read_text().startswith("time_s,reference,")
    for path in (folder / "trajectories.png", tmp_path / "front_pairs.png",
                 tmp_path / "front_parallel.png"):
        assert_valid_png(path)


def test_resimulate_compromise_runs_the_compromise_pick(toy_store, tmp_path):
    assert explore(toy_store, "front2", tmp_path, "--resimulate", "compromise") == 0
    index = json.loads((tmp_path / "compromise.json").read_text())["index"]
    folders = sorted(p.name for p in tmp_path.glob("resimulated_*"))
    assert folders == [f"resimulated_{index}"]
    row = read_front(tmp_path)[index]
    metrics = json.loads((tmp_path / folders[0] / "metrics.json").read_text())
    assert (metrics["J_st"], metrics["J_size"]) == (float(row["J_st"]), float(row["J_size"]))


@pytest.mark.parametrize("study, args, message", [
    ("nope", [], "no study 'nope'"),
    ("single", [], "is not multi-objective"),
    ("front2", ["--weights", "1"], "expected 2 weights"),
    ("front2", ["--weights", "1", "2", "3"], "expected 2 weights"),
    ("front2", ["--weights", "1,-0.5"], "must be a number >= 0"),
    ("front2", ["--weights", "a,b"], "expected numbers"),
    ("front2", ["--m", "0"], "--m: expected an integer >= 1"),
    ("front2", ["--m", "-3"], "--m: expected an integer >= 1"),
    ("front2", ["--resimulate", "99"], "--resimulate: expected an index"),
    ("front2", ["--resimulate", "-1"], "--resimulate: expected an index"),
    ("gone", ["--resimulate", "0"], "manifest not found"),
    ("front2", ["--pool", "nope"], "no study 'nope'"),
    ("front2", ["--pool", "single", "shorter"], "--pool: study 'shorter' was evaluated "
                                                "otherwise than 'front2' (settings_hash"),
])
def test_bad_input_is_one_line_and_exit_2(toy_store, tmp_path, capsys, study, args, message):
    out = tmp_path / "out"
    assert explore(toy_store, study, out, *args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ccdmpc: error: ") and message in err, err
    assert not out.exists()  # everything is checked before anything is written


def test_missing_store_is_one_line_and_exit_2(tmp_path, capsys):
    assert explore(tmp_path / "nowhere.sqlite", SHORT, tmp_path / "out") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "store not found" in err
    assert not (tmp_path / "nowhere.sqlite").exists()
