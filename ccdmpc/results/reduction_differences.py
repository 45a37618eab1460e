"""Table 5's differences from the paper: each reduction against the initial design.

A reduction is ``(J_initial - J_design) / J_initial`` in %, ours from the stored runs
beside the paper's printed cell. One differs when it is more than
:data:`DIFFERENCE_LIMIT` of the paper's away from it (any non-zero one against a printed
0 %, and a finite one against a printed ∞). A reduction is made of the figure at two
designs, so its causes are those the causes file states for the figure at either.
"""

from __future__ import annotations

import math

from ccdmpc.study.reader import DESIGNS, TITLES

#: A difference from the paper is listed above this relative size.
DIFFERENCE_LIMIT = 0.10
#: The designs Table 5 compares with the initial design.
REDUCED = ("plant_only", "sequential", "simultaneous")


def cause_numbers(causes: list[dict], roles, key: str) -> list[int]:
    """The numbers (from 1) of the causes that explain ``key`` at any of ``roles``."""
    return [k for k, c in enumerate(causes, start=1) if key in c.get("figures", ())
            and any(role in c.get("designs", DESIGNS) for role in roles)]


def printed_percent(text: str) -> float | None:
    """A printed Table 5 cell as a signed % (a reduction > 0, an increase < 0; None: none).
    """
    words = text.split()
    if len(words) != 2 or words[1] not in ("reduction", "increase"):
        return None
    number = math.inf if words[0] == "∞" else float(words[0].rstrip("%"))
    return number if words[1] == "reduction" else -number


def reduction_percent(initial: float | None, value: float | None) -> float | None:
    """Our reduction in % (None where a figure is missing; ±∞ from a zero initial)."""
    if initial is None or value is None:
        return None
    if initial == 0:
        return 0.0 if value == 0 else -math.inf
    return (initial - value) / abs(initial) * 100.0


def _differs(ours: float, paper: float) -> bool:
    if math.isinf(paper) or paper == 0:
        return ours != paper
    return abs(ours - paper) > DIFFERENCE_LIMIT * abs(paper)


def _cell(percent: float) -> str:
    if math.isinf(percent):
        return "∞ increase" if percent < 0 else "∞ reduction"
    return f"{percent:.1f}% reduction" if percent >= 0 else f"{-percent:.1f}% increase"


def reduction_difference_lines(runs: dict, reference, causes: list[dict],
                               figures: tuple) -> tuple[list[str], int]:
    """The Markdown rows of Table 5's differences (``figures``: (key, label) pairs) and
    how many have no stated cause."""
    rows, uncovered = [], 0
    initial = runs.get("initial")
    for role in REDUCED:
        design = runs.get(role)
        for key, label in figures:
            paper = printed_percent(reference.reduction(role, key))
            if paper is None or initial is None or design is None:
                continue
            ours = reduction_percent(initial.value(key), design.value(key))
            if ours is None or not _differs(ours, paper):
                continue
            numbers = cause_numbers(causes, ("initial", role), key)
            uncovered += not numbers
            rows.append(f"| {TITLES[role]} | {label} | {_cell(ours)} | {_cell(paper)} | "
                        f"{', '.join(f'({k})' for k in numbers) or 'not stated yet'} |")
    if not rows:
        return [], 0
    return (["", "Table 5, each design's reduction against the initial design (the causes of "
             "a figure at either design):", "",
             "| design | figure | ours | paper | cause |", "|---|---|---|---|---|", *rows],
            uncovered)
