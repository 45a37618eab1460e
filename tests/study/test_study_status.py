"""``ccdmpc status``: progress of a study read from its store, also while it runs."""

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

from study_helpers import count_rows

from ccdmpc.cli import main
from ccdmpc.study.optimize import run_study

SLOW = {"algorithm": {"pop_size": 6, "n_gen": 60}, "run": {"until_s": 8.0}}


def _progress_rows(store) -> int:
    return count_rows(store, "progress")


def status(store, study="toy"):
    return subprocess.run([sys.executable, "-m", "ccdmpc.cli", "status", study, "--store",
                           str(store)], capture_output=True, text=True, timeout=600)


def test_status_of_a_study_running_in_another_process(manifest, tmp_path):
    path = manifest(SLOW)
    store = tmp_path / "running.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "ccdmpc.cli", "optimize", str(path),
                             "--store", str(store), "--workers", "1"], cwd=path.parent,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        end = time.monotonic() + 240
        while _progress_rows(store) < 2:
            assert proc.poll() is None, f"finished too early: {proc.communicate()}"
            assert time.monotonic() < end, "no generation recorded"
            time.sleep(0.05)
        shown = status(store)
        still_running = proc.poll() is None
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)
    assert shown.returncode == 0, shown.stderr
    text = shown.stdout
    assert still_running, "the study finished before status ran: make it longer"
    assert f"running (process {os.uname().nodename}:{proc.pid})" in text, text
    m = re.search(r"generation (\d+)/60 done \S+: evaluations (\d+)/360 \(this session: "
                  r"simulated (\d+), from the store (\d+); failed (\d+)\)", text)
    assert m, text
    gen, done, simulated, from_store, failed = map(int, m.groups())
    db = sqlite3.connect(store)
    try:
        members = db.execute("SELECT COUNT(*), SUM(e.status = 'failed') FROM study_members m "
                             "JOIN evaluations e ON e.key = m.key WHERE m.study = 'toy' AND "
                             "m.generation <= ?", (gen,)).fetchone()
        session = db.execute("SELECT MAX(id) FROM sessions").fetchone()[0]
        first = db.execute("SELECT COUNT(*) FROM evaluations WHERE session = ? AND key IN "
                           "(SELECT key FROM study_members WHERE study = 'toy' AND "
                           "generation <= ?)", (session, gen)).fetchone()[0]
        best = db.execute("SELECT best_value FROM generations WHERE study = 'toy' AND "
                          "generation = ?", (gen,)).fetchone()[0]
    finally:
        db.close()
    assert gen >= 2
    assert done == members[0] == 6 * gen
    assert failed == (members[1] or 0)
    assert simulated == first and from_store == 0
    assert f"best J_tot_m4 so far: {best:.6g}" in text
    assert re.search(r"rate [\d.e+]+ evaluations/h, elapsed \d+:\d\d:\d\d \(this session\), "
                     r"time left ~\d+:\d\d:\d\d", text), text
    assert re.search(r"session \d+ \(started .*\): \d+ simulated", text), text

    # killed: the status says so, and reading the store wrote nothing
    after = status(store)
    assert after.returncode == 0 and "is gone" in after.stdout, after.stdout


def test_status_after_resume_counts_the_store(manifest, tmp_path):
    path = manifest()
    store = tmp_path / "s.sqlite"
    run_study(path, store_path=store, progress=False)
    run_study(path, store_path=store, resume=True, progress=False)
    text = status(store).stdout
    assert "finished" in text.splitlines()[0]
    assert "evaluations 12/12 (this session: simulated 0, from the store 12; failed 0)" in text


def test_status_bad_input_is_one_line_and_exit_2(manifest, tmp_path, capsys):
    assert main(["status", "toy", "--store", str(tmp_path / "missing.sqlite")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "store not found" in err
    path = manifest()
    store = tmp_path / "s.sqlite"
    run_study(path, store_path=store, progress=False)
    before = store.stat().st_mtime_ns
    assert main(["status", "other", "--store", str(store)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no study 'other'" in err and "'toy'" in err
    assert main(["status", "toy", "--store", str(store)]) == 0
    assert store.stat().st_mtime_ns == before


def test_status_of_a_store_without_progress_records(manifest, tmp_path):
    """Stores written before the progress table existed are read from ``generations``."""
    path = manifest()
    store = tmp_path / "old.sqlite"
    run_study(path, store_path=store, progress=False)
    db = sqlite3.connect(store)
    db.execute("DROP TABLE progress")
    db.commit()
    db.close()
    shown = status(store)
    assert shown.returncode == 0, shown.stderr
    assert "generation 3/3 done" in shown.stdout and "no progress records" in shown.stdout
