"""Bad study manifests and store clashes: one line on stderr, exit 2, nothing written."""

import hashlib
import sqlite3
import subprocess
import sys

import pytest
from study_helpers import ROOT, table_counts

from ccdmpc.cli import main
from ccdmpc.study.study_manifest import load_study_manifest

FREE = ["parallel_strings", "dt_s", "epsilon", "tracking_weight"]

BAD = [
    # sections and keys
    ({"extra": {"a": 1}}, "unknown section [extra]"),
    ({"algorithm": None}, "missing section [algorithm]"),
    ({"variables": None}, "missing section [variables]"),
    ({"run": None}, "missing section [run]"),
    ({"study": {"title": "x"}}, "[study] unknown key 'title'"),
    ({"study": {"name": "a b"}}, "[study] name 'a b'"),
    ({"algorithm": {"generations": 3}}, "[algorithm] unknown key 'generations'"),
    ({"algorithm": {"name": None}}, "[algorithm] missing key 'name'"),
    ({"algorithm": {"seed": None}}, "[algorithm] missing key 'seed'"),
    ({"execution": {"threads": 2}}, "[execution] unknown key 'threads'"),
    ({"variables": {"locked": []}}, "[variables] unknown key 'locked'"),
    ({"plant": {"integrator": "BDF"}}, "[plant]: unknown key 'integrator'"),
    # types
    ({"algorithm": {"pop_size": "60"}}, "pop_size must be an integer"),
    ({"algorithm": {"n_gen": 2.5}}, "n_gen must be an integer"),
    ({"algorithm": {"seed": True}}, "seed must be an integer"),
    ({"algorithm": {"objectives": "J_st"}}, "objectives must be a list of strings"),
    ({"variables": {"free": "parallel_strings"}}, "free must be a list of strings"),
    ({"variables": {"free": FREE[1:], "fixed": {"parallel_strings": "two"}}},
     "fixed.parallel_strings must be a number"),
    ({"execution": {"workers": "2"}}, "workers must be an integer"),
    ({"execution": {"store": 3}}, "store must be a string"),
    ({"run": {"until_s": "long"}}, "until_s must be a number"),
    # values
    ({"algorithm": {"name": "cmaes"}}, "unknown algorithm 'cmaes'"),
    ({"algorithm": {"pop_size": 1}}, "pop_size must be an integer >= 2"),
    ({"algorithm": {"n_gen": 0}}, "n_gen must be an integer >= 1"),
    ({"algorithm": {"objectives": ["J_fun"]}}, "unknown objective 'J_fun'"),
    ({"algorithm": {"objectives": ["J_st", "J_size"]}}, "ga minimizes exactly one"),
    ({"algorithm": {"name": "nsga2", "objectives": ["J_st"]}}, "nsga2 needs two or more"),
    ({"algorithm": {"name": "nsga2"}}, "missing key 'objectives'"),
    ({"algorithm": {"objectives": ["J_st", "J_st"]}}, "lists 'J_st' twice"),
    ({"controller": {"solver": "NOPE"}}, "[controller]: solver 'NOPE' is not installed"),
    ({"controller": {"dt_s": 1.0}}, "dt_s is a controller design variable"),
    ({"controller": {"horizon": 0}}, "horizon must be an integer >= 1"),
    ({"execution": {"backend": "mpi"}}, "unknown backend 'mpi'"),
    ({"execution": {"workers": 0}}, "workers must be an integer >= 1"),
    ({"execution": {"scheduler": "tcp://x:1"}}, "scheduler is only used with backend"),
    ({"execution": {"wall_time_limit_s": 0.0}}, "wall_time_limit_s must be > 0"),
    ({"execution": {"max_mpc_failures": -1}}, "max_mpc_failures must be an integer >= 0"),
    ({"run": {"until_s": -1.0}}, "until_s must be > 0"),
    ({"run": {"cycle": "nope.csv"}}, "drive-cycle file not found"),
    ({"run": {"cycle": "wltp"}}, "cycle"),
    # variables
    ({"variables": {"free": []}}, "at least one variable must be free"),
    ({"variables": {"free": [*FREE, "wings"]}}, "unknown design variable 'wings'"),
    ({"variables": {"free": FREE[:3]}}, "tracking_weight is neither free, fixed nor"),
    ({"variables": {"fixed": {"dt_s": 1.0}}}, "dt_s is in both free and fixed"),
    ({"variables": {"free": FREE[1:], "fixed": {"parallel_strings": 50.0}}},
     "fixed.parallel_strings = 50: expected a number in [1, 5]"),
    ({"variables": {"free": FREE[:3], "fixed": {"tracking_weight": 150}}},
     "fixed.tracking_weight = 150: expected one of [10, 25, 50, 100"),
    ({"variables": {"free": ["parallel_strings", "epsilon", "tracking_weight"],
                    "fixed": {"dt_s": 1.5}}}, "fixed.dt_s = 1.5: expected one of [0.5, 1, 2, 3]"),
    ({"variables": {"fixed": {"wings": 1.0}}}, "fixed.wings: unknown design variable"),
    ({"variables": {"free": FREE[1:], "from_study": {"study": "x", "extra": 1}}},
     "from_study: unknown key 'extra'"),
    ({"variables": {"free": FREE[1:], "from_study": {"variables": ["parallel_strings"]}}},
     "from_study: missing key 'study'"),
    ({"variables": {"free": FREE[1:], "from_study": {"study": "plant_only"}}},
     "study 'plant_only' not found"),
    # problem
    ({"run": {"problem": "no_such_problem"}}, "unknown problem 'no_such_problem'"),
]


@pytest.mark.parametrize("changes, expected", BAD, ids=[e for _, e in BAD])
def test_bad_manifest_is_one_line_exit_2_and_writes_nothing(manifest, tmp_path, capsys,
                                                            changes, expected):
    path = manifest(changes)
    store = tmp_path / "store.sqlite"
    code = main(["optimize", str(path), "--store", str(store), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("ccdmpc: error: "), err
    assert expected in err, err
    assert "Traceback" not in err
    if "unknown problem" not in expected:
        assert str(path) in err  # names the file
    assert not store.exists()


@pytest.mark.parametrize("text, expected", [
    ("[run\nproblem = 1", "malformed TOML"),
    ("", "missing section [algorithm]"),
])
def test_unreadable_manifest(tmp_path, capsys, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["optimize", str(path), "--store", str(tmp_path / "s.sqlite")]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1
    assert main(["optimize", str(tmp_path / "missing.toml")]) == 2
    assert "manifest not found" in capsys.readouterr().err
    assert not (tmp_path / "s.sqlite").exists()


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_store_clashes_are_refused_without_writing(manifest, tmp_path, capsys):
    store = tmp_path / "store.sqlite"
    one = {"algorithm": {"n_gen": 1, "pop_size": 2}}
    assert main(["optimize", str(manifest(one)), "--store", str(store), "--quiet"]) == 0
    capsys.readouterr()
    counts = table_counts(store)
    # the same study again without --resume
    assert main(["optimize", str(manifest(one)), "--store", str(store), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "study 'toy' already exists" in err and "--resume" in err and err.count("\n") == 1
    # resumed with another manifest: refused, with what changed
    changed = manifest({**one, "algorithm": {"n_gen": 1, "pop_size": 2, "seed": 8}})
    assert main(["optimize", str(changed), "--store", str(store), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "cannot resume study 'toy'" in err and '"seed": 7' in err and '"seed": 8' in err
    other = manifest({**one, "run": {"until_s": 3.0}})
    assert main(["optimize", str(other), "--store", str(store), "--resume", "--quiet"]) == 2
    assert "manifest settings" in capsys.readouterr().err
    assert table_counts(store) == counts
    # a store of another schema version, or not a store at all
    old = tmp_path / "old.sqlite"
    db = sqlite3.connect(old)
    db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
    db.execute("INSERT INTO meta VALUES ('schema_version', '0')")
    db.commit()
    db.close()
    before = _digest(old)
    assert main(["optimize", str(manifest(one)), "--store", str(old), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "schema version 0" in err and "never mixed" in err
    assert _digest(old) == before
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not a database" * 100)
    before = _digest(junk)
    assert main(["optimize", str(manifest(one)), "--store", str(junk), "--quiet"]) == 2
    assert "not a ccdmpc store" in capsys.readouterr().err
    assert _digest(junk) == before


def test_model_version_mismatch_on_resume_is_refused(manifest, tmp_path, capsys, monkeypatch):
    from ccdmpc.study import versions

    store = tmp_path / "store.sqlite"
    one = {"algorithm": {"n_gen": 1, "pop_size": 2}}
    assert main(["optimize", str(manifest(one)), "--store", str(store), "--quiet"]) == 0
    capsys.readouterr()
    counts = table_counts(store)
    real = versions.model_version
    monkeypatch.setattr(versions, "model_version", lambda p: "0" * 64 if p else real(p))
    assert main(["optimize", str(manifest(one)), "--store", str(store), "--resume",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "model version changed" in err and "never mixed" in err
    assert table_counts(store) == counts


def test_cli_subprocess_error_has_no_traceback(manifest, tmp_path):
    path = manifest({"algorithm": {"name": "cmaes"}})
    proc = subprocess.run([sys.executable, "-m", "ccdmpc.cli", "optimize", str(path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "Traceback" not in proc.stderr
    assert "unknown algorithm 'cmaes'" in proc.stderr
    assert not (tmp_path / "store.sqlite").exists()


@pytest.mark.parametrize("name", ["plant_only", "sequential", "simultaneous", "pareto",
                                  "pareto_2obj", "smoke"])
def test_shipped_study_manifests_are_valid(name):
    m = load_study_manifest(ROOT / "experiments" / f"{name}.toml")
    assert m.name == name
    sizes = {"plant_only": (60, 30, 6), "sequential": (30, 10, 3), "simultaneous": (90, 20, 9),
             "pareto": (90, 20, 9), "pareto_2obj": (90, 20, 9), "smoke": (4, 2, 9)}[name]
    assert (m.algorithm.pop_size, m.algorithm.n_gen, len(m.variables.free)) == sizes
    if name == "plant_only":
        assert m.variables.fixed == {"dt_s": 1.0, "epsilon": 0.25, "tracking_weight": 100.0}
    if name == "sequential":
        assert m.variables.from_study.study == "plant_only"
        assert len(m.variables.from_study.variables) == 6
    if name.startswith("pareto"):
        assert m.algorithm.name == "nsga2"
    assert m.algorithm.objectives == {"pareto": ("J_st", "J_sc", "J_en", "J_size"),
                                      "pareto_2obj": ("J_st", "J_size")}.get(name,
                                                                             ("J_tot_m4",))
