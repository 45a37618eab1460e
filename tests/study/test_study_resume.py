"""kill -9 in the middle of ``ccdmpc optimize``, then ``--resume``: nothing lost or repeated,
and the same final result as an uninterrupted run."""

import os
import signal
import sqlite3
import subprocess
import sys
import time

from study_helpers import count_rows, snapshot

from ccdmpc.cli import main
from ccdmpc.study.optimize import run_study

LONGER = {"algorithm": {"pop_size": 6, "n_gen": 4}, "run": {"until_s": 8.0},
          "execution": {"workers": 2}}


def stored(store) -> int:
    return count_rows(store, "evaluations")


def start(path, store, *extra):
    return subprocess.Popen([sys.executable, "-m", "ccdmpc.cli", "optimize", str(path),
                             "--store", str(store), *extra], cwd=path.parent,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def kill_when(proc, store, count, group: bool, timeout=1200):
    end = time.monotonic() + timeout
    while stored(store) < count:
        assert proc.poll() is None, f"finished before the kill: {proc.communicate()}"
        assert time.monotonic() < end, "no progress"
        time.sleep(0.02)
    if group:
        os.killpg(proc.pid, signal.SIGKILL)  # parent and its workers (a node failure)
    else:
        os.kill(proc.pid, signal.SIGKILL)  # the parent only (kill -9 PID)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    return stored(store)


def cleanup(proc):
    try:
        os.killpg(proc.pid, signal.SIGKILL)  # orphaned workers, if any are left
    except ProcessLookupError:
        pass


def test_resume_after_sigkill_matches_an_uninterrupted_run(manifest, tmp_path, capsys):
    path = manifest(LONGER)
    store = tmp_path / "killed.sqlite"
    reference = tmp_path / "reference.sqlite"
    full = run_study(path, store_path=reference, workers=1, progress=False)
    assert full.n_simulated == 24

    first = start(path, store)
    try:
        at_first_kill = kill_when(first, store, 7, group=False)
    finally:
        cleanup(first)
    assert 7 <= at_first_kill < 24

    # without --resume the existing study is refused
    assert main(["optimize", str(path), "--store", str(store), "--quiet"]) == 2
    assert "pass --resume" in capsys.readouterr().err

    second = start(path, store, "--resume")
    try:
        at_second_kill = kill_when(second, store, at_first_kill + 6, group=True)
    finally:
        cleanup(second)
    assert at_second_kill < 24

    third = start(path, store, "--resume")
    out, err = third.communicate(timeout=1200)
    cleanup(third)
    assert third.returncode == 0, err
    assert "(resuming)" in out and "gen   4/4" in out

    assert snapshot(store, "toy") == snapshot(reference, "toy")
    db = sqlite3.connect(store)
    sessions = db.execute("SELECT resumed, n_simulated, n_from_store, outcome FROM sessions "
                          "ORDER BY id").fetchall()
    n_stored = db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
    db.close()
    assert [s[0] for s in sessions] == [0, 1, 1]
    assert [s[3] for s in sessions] == [None, None, "finished"]  # two were killed
    assert sessions[1][2] >= at_first_kill and sessions[2][2] >= at_second_kill
    # none lost, none repeated: every evaluation was simulated exactly once overall
    assert sum(s[1] for s in sessions) == n_stored == full.n_simulated


def test_resume_works_after_a_refactor(manifest, tmp_path, monkeypatch):
    """A partial run, then a checkout where code was refactored (a private function renamed,
    comments in the MPC and the problem, a helper of the problem renamed) resumes it."""
    import shutil

    from study_helpers import ROOT

    import ccdmpc.study.worker as worker

    path = manifest()
    store = tmp_path / "store.sqlite"
    calls = []
    real = worker.evaluate_design

    def interrupted(*args, **kwargs):
        if len(calls) == 5:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", interrupted)
    try:
        run_study(path, store_path=store, workers=1, progress=False)
    except KeyboardInterrupt:
        pass
    assert stored(store) == 5

    checkout = tmp_path / "refactored"
    shutil.copytree(ROOT / "ccdmpc", checkout / "ccdmpc",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "problems", checkout / "problems",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", checkout)
    edits = {"ccdmpc/study/optimize.py": [("_study_record", "_make_study_record")],
             "ccdmpc/mpc/settings.py": [('"""', '"""Refactored. ', 1)],
             "problems/toys/battery_bus.py": [("docv", "_ocv_slope")]}
    for name, replacements in edits.items():
        file = checkout / name
        text = file.read_text()
        for old, new, *count in replacements:
            assert old in text
            text = text.replace(old, new, *count)
        file.write_text(text + "\n# refactored\n")
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    done = subprocess.run([sys.executable, "-m", "ccdmpc.cli", "optimize", str(path), "--store",
                           str(store), "--resume"], cwd=checkout, env=env, text=True,
                          capture_output=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    assert "from store 5" in done.stdout, done.stdout
    assert stored(store) == 12
