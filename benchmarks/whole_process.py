"""The whole ``ccdmpc simulate`` process of the base design, this checkout against another
one, run in turn (A B A B ...) so that the ratio survives the machine's drift.

Each run is a fresh process with ``PYTHONPATH`` set to its checkout (a checkout's own
``problems/`` is then its problem package); wall time is the parent's monotonic clock
around the child, peak memory the child's own ``ru_maxrss`` (``os.wait4``). One warm-up run
of each checkout is not counted (numba's and cvxpy's caches are then warm: "second run").
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MANIFEST = "experiments/validate_base.toml"


def _run_once(checkout: Path, until_s: float | None) -> dict:
    """One ``simulate`` process in ``checkout``: wall seconds, peak RSS (MB), exit code."""
    out = tempfile.mkdtemp(prefix="ccdmpc-bench-")
    cmd = [sys.executable, "-m", "ccdmpc.cli", "simulate", MANIFEST, "--out", out]
    if until_s is not None:
        cmd += ["--until", f"{until_s:g}"]
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=checkout, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {"wall_s": wall, "peak_rss_mb": usage.ru_maxrss / 1024.0,
            "cpu_s": usage.ru_utime + usage.ru_stime, "exit": proc.returncode}


def bench_whole_process(baseline: Path, until_s: float | None, rounds: int) -> dict:
    """``rounds`` alternating pairs (this checkout, ``baseline``) after one warm-up each."""
    here = Path(__file__).resolve().parents[1]
    _run_once(here, until_s)
    _run_once(baseline, until_s)
    pairs = []
    for _ in range(rounds):
        a = _run_once(here, until_s)
        b = _run_once(baseline, until_s)
        pairs.append({"this": a, "baseline": b, "ratio": b["wall_s"] / a["wall_s"]})
    return {
        "baseline": str(baseline), "until_s": until_s, "rounds": rounds, "pairs": pairs,
        "this_wall_s": statistics.median(p["this"]["wall_s"] for p in pairs),
        "baseline_wall_s": statistics.median(p["baseline"]["wall_s"] for p in pairs),
        "speedup": statistics.median(p["ratio"] for p in pairs),
        "this_peak_rss_mb": max(p["this"]["peak_rss_mb"] for p in pairs),
        "exits": sorted({p["this"]["exit"] for p in pairs} | {p["baseline"]["exit"]
                                                             for p in pairs}),
    }


def render_whole_process(w: dict) -> list[str]:
    """Markdown lines of :func:`bench_whole_process`'s result."""
    span = "full UDDS" if w["until_s"] is None else f"first {w['until_s']:g} s of UDDS"
    lines = ["## The whole `ccdmpc simulate` process, side by side", "",
             f"`{MANIFEST}` ({span}), this checkout and `{Path(w['baseline']).name}` run in "
             f"turn, {w['rounds']} pairs after one warm-up each; speed-up = baseline wall / "
             "this wall, pair by pair.", "",
             "| pair | this (s) | baseline (s) | speed-up | this peak RSS (MB) |",
             "|---|---|---|---|---|"]
    for i, p in enumerate(w["pairs"], 1):
        lines.append(f"| {i} | {p['this']['wall_s']:.1f} | {p['baseline']['wall_s']:.1f} | "
                     f"{p['ratio']:.2f} | {p['this']['peak_rss_mb']:.0f} |")
    lines += ["", f"Median speed-up **{w['speedup']:.2f}x** (this {w['this_wall_s']:.1f} s, "
                  f"baseline {w['baseline_wall_s']:.1f} s); exit codes {w['exits']}.", ""]
    return lines


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", type=Path, help="the other checkout (e.g. a worktree)")
    parser.add_argument("--until", type=float, default=None)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    result = bench_whole_process(args.baseline.resolve(), args.until, args.rounds)
    print(json.dumps(result, indent=2))
    print("\n".join(render_whole_process(result)))
