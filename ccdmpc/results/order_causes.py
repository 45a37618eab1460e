"""Why a step of the paper's order does not hold: the causes that name the step.

A cause of the causes file may name steps of the paper's order (simultaneous < sequential
< plant-only < initial) in ``orders``, each written ``"better < worse"`` with two
neighbouring roles of :data:`ccdmpc.results.paper_tables.ORDER`, for example
``orders = ["simultaneous < sequential"]``. A step whose reruns' ranges separate the other
way, or overlap, in either total of :data:`ccdmpc.results.paper_tables.ORDER_METRICS`
cites the causes that name it; a step no cause names says so.
"""

from __future__ import annotations

from ccdmpc.results.paper_tables import ORDER, ORDER_METRICS
from ccdmpc.results.spread import separation
from ccdmpc.study.reader import TITLES

#: The steps of the paper's order, as (better role, worse role).
ORDER_STEPS = tuple(zip(ORDER, ORDER[1:], strict=False))


def order_step(text: str) -> tuple[str, str] | None:
    """``"a < b"`` as the step ``(a, b)``; None when it is not a step of :data:`ORDER`."""
    parts = [part.strip() for part in str(text).split("<")]
    step = tuple(parts) if len(parts) == 2 else None
    return step if step in ORDER_STEPS else None


def unheld_totals(runs: dict, step: tuple[str, str]) -> list[str]:
    """The labels of the totals in which ``step`` does not hold beyond the reruns' spread
    (its ranges separate the other way or overlap); a step with a design or its reruns
    missing has none."""
    better, worse = runs.get(step[0]), runs.get(step[1])
    if better is None or worse is None:
        return []
    out = []
    for metric, label in ORDER_METRICS:
        a, b = better.span(metric), worse.span(metric)
        if a is not None and b is not None and separation(a, b) != "separated":
            out.append(label)
    return out


def order_cause_lines(runs: dict, causes: list[dict]) -> list[str]:
    """One line per step that does not hold, citing the causes that name it ("not stated
    yet" when none does)."""
    lines = []
    for step in ORDER_STEPS:
        totals = unheld_totals(runs, step)
        if not totals:
            continue
        numbers = [k for k, c in enumerate(causes, start=1)
                   if step in (order_step(o) for o in c.get("orders", ()))]
        cited = ", ".join(f"({k})" for k in numbers) or "not stated yet"
        lines.append(f"- Why {TITLES[step[0]]} < {TITLES[step[1]]} does not hold in "
                     f"{' and '.join(totals)}: {cited}.")
    return lines
