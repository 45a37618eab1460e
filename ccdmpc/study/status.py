"""``ccdmpc status STUDY``: how far a study is, read from its store (read-only).

Works while the study runs in another process: the store is opened read-only and SQLite's
WAL journal lets a reader see every committed generation and evaluation without blocking
the writer. The numbers are those the optimizer records as each generation finishes (the
``progress`` table), plus the live counters of the running session (``sessions``).
"""

from __future__ import annotations

import socket
from pathlib import Path

from ccdmpc.study.population import format_duration
from ccdmpc.study.reader import StoreReader
from ccdmpc.study.store import StoreError, process_alive


def _state(record: dict) -> str:
    if record["status"] == "finished":
        return f"finished {record.get('finished_at') or ''}".rstrip()
    owner = record.get("owner")
    if not owner:
        return "stopped (continue it with ccdmpc optimize MANIFEST --resume)"
    host, _, pid = owner.rpartition(":")
    if host == socket.gethostname() and pid.isdigit() and not process_alive(int(pid)):
        return f"stopped: process {owner} is gone (continue it with --resume)"
    return f"running (process {owner})"


def _value(v) -> str:
    return "-" if v is None else f"{v:.6g}"


def status_report(store_path: str | Path, name: str) -> str:
    """The status of study ``name`` as lines of text (raises StoreError for bad input)."""
    store = StoreReader(store_path)
    try:
        record = store.study(name)
        if record is None:
            raise StoreError(f"{store_path}: no study {name!r} in the store; stored studies: "
                             f"{store.study_names() or 'none'}")
        algorithm = record["definition"].get("algorithm", {})
        pop, n_gen = algorithm.get("pop_size"), algorithm.get("n_gen")
        progress = store.progress(name)
        generations = store.generations(name)
        sessions = store.sessions(name)
        n_members = store.db.execute("SELECT COUNT(*) FROM study_members WHERE study = ?",
                                     (name,)).fetchone()[0]
    finally:
        store.close()
    lines = [f"study {name!r} ({record['algorithm']}, population {pop} x {n_gen} "
             f"generations, objectives {', '.join(record['objectives'])}): "
             f"{_state(record)}"]
    last = progress[-1] if progress else None
    session = sessions[-1] if sessions else None
    if last is not None:
        lines.append(
            f"generation {last['generation']}/{last['n_generations']} done "
            f"{last['finished_at']}: evaluations {last['n_evaluations']}/{last['n_planned']} "
            f"(this session: simulated {last['n_simulated']}, from the store "
            f"{last['n_from_store']}; failed {last['n_failed']})")
        lines.append(f"best {last['best_objective']} so far: {_value(last['best_value'])}"
                     + (f" (evaluation {last['best_key'][:12]})" if last["best_key"] else ""))
        rate = last["rate_per_hour"]
        lines.append(f"rate {_value(rate)} evaluations/h, elapsed "
                     f"{format_duration(last['elapsed_s'])} (this session), time left ~"
                     f"{format_duration(last['remaining_s'])}")
    elif generations:  # a store written before progress records existed
        g = generations[-1]
        lines.append(f"generation {g['generation']}/{n_gen} done {g['finished_at']}: "
                     f"evaluations {g['n_evaluations']}/{(pop or 0) * (n_gen or 0)}; best "
                     f"{_value(g['best_value'])} (no progress records in this store)")
    else:
        lines.append("no generation finished yet")
    if session is not None and session["outcome"] is None and _state(record).startswith(
            "running"):
        since = session["n_simulated"] - (last["n_simulated"] if last is not None
                                          and last["session"] == session["id"] else 0)
        lines.append(f"session {session['id']} (started {session['started_at']}, "
                     f"{session['workers']} worker(s) on {session['backend']}): "
                     f"{session['n_simulated']} simulated, {session['n_from_store']} from the "
                     f"store; {since} simulated since the last finished generation; "
                     f"{n_members} individuals recorded")
    return "\n".join(lines)
