"""A report of the evaluations stored so far for one study (also an unfinished one).

``ccdmpc tables`` reports finished generations only; this lists every stored evaluation
of a study, so that a study run in parts shows what has run.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

COLUMNS = ("J_st", "J_sc", "J_en", "J_size", "J_tot_m1", "J_tot_m4")


def partial_study_report(store: Path, study: str, out: Path) -> Path:
    """Write a Markdown table of ``study``'s stored evaluations (best ``J_tot_m4`` first)."""
    con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    try:
        rows = con.execute(
            "select design, status, reason, J_st, J_sc, J_en, J_size, J_tot_m1, J_tot_m4, "
            "metrics, wall_s from evaluations where study = ? order by created_at",
            (study,)).fetchall()
    finally:
        con.close()
    records = []
    for design, status, reason, *objectives, metrics, wall in rows:
        d = json.loads(design)
        m = json.loads(metrics) if metrics else {}
        records.append((d, status, reason, objectives, m, wall))
    ok = [r for r in records if r[1] == "ok" and r[3][5] is not None]
    ok.sort(key=lambda r: r[3][5])
    names = list(ok[0][0]["plant"]) if ok else []
    lines = [f"# Study `{study}`: the evaluations stored so far", "",
             f"From `{store}`: {len(records)} evaluations ({len(ok)} ok). The study runs in "
             "parts (`ccdmpc optimize ... --resume`); this table lists every stored evaluation, "
             "best J_tot (m = 4) first. Full UDDS, phi = (1 s, 0.25, 100).", "",
             "| # | " + " | ".join(names) + " | " + " | ".join(COLUMNS)
             + " | mean error (mph) | wall (s) |",
             "|" + "---|" * (len(names) + len(COLUMNS) + 3)]
    for k, (d, _, _, obj, m, wall) in enumerate(ok, start=1):
        values = " | ".join(f"{d['plant'][n]:.3g}" for n in names)
        objs = " | ".join(f"{v:.4g}" for v in obj)
        err = m.get("mean_abs_speed_error_mph")
        lines.append(f"| {k} | {values} | {objs} | {err:.3g} | {wall:.0f} |")
    failed = [r for r in records if r[1] != "ok"]
    if failed:
        lines += ["", "Failed evaluations:", ""]
        lines += [f"- {json.dumps(r[0]['plant'])}: {r[2]}" for r in failed]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    return out
