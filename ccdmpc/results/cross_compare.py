"""One design against another on one cycle (or a set of cycles), in the figure both GAs
minimize, with both values' ranges over the plant-tolerance reruns and whether they
separate (:func:`ccdmpc.results.spread.separation`). The objectives are dimensionless
(scaled as in Eqs. 5-8)."""

from __future__ import annotations

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.results.cells import number_cell
from ccdmpc.results.spread import NOT_RUN, DesignRuns, separation, telling_digits

#: The figure the two closing statements compare (the one both GAs minimize).
COMPARED = (MINIMIZED_TOTAL, "J_tot (m = 4)")
#: The objectives whose stored-run change the statements list beside it.
BESIDE = ("J_st", "J_sc", "J_en")


def _span_text(runs: DesignRuns, metric: str, digits: int) -> str:
    span = runs.span(metric)
    value = number_cell(runs.value(metric), digits)
    if span is None:
        return f"{value} [{NOT_RUN}]"
    return f"{value} [{number_cell(span[0], digits)}, {number_cell(span[1], digits)}]"


def _changes(a: DesignRuns, b: DesignRuns) -> str:
    """The stored-run change of :data:`BESIDE` from ``b`` to ``a`` in %."""
    parts = []
    for name in BESIDE:
        x, y = a.value(name), b.value(name)
        if x is not None and y:
            parts.append(f"{name} {(x - y) / abs(y) * 100:+.1f} %")
    return ", ".join(parts)


def comparison(cycle: str, worse: tuple[str, DesignRuns], better: tuple[str, DesignRuns],
               verbs: tuple[str, str]) -> str:
    """How design ``worse`` fares against ``better`` on ``cycle`` in :data:`COMPARED`:
    the change in %, both values with their ranges, the other objectives' changes, and
    whether the ranges separate (``verbs``: the words for a loss and for a gain)."""
    metric, label = COMPARED
    (wname, w), (bname, b) = worse, better
    wv, bv = w.value(metric), b.value(metric)
    if wv is None or bv is None or not bv:
        return f"On {cycle}: {label} is missing for {wname} or {bname}."
    change = (wv - bv) / abs(bv) * 100
    verb = verbs[0] if change >= 0 else verbs[1]
    ws, bs = w.span(metric), b.span(metric)
    digits = 3  # enough digits to show ranges that separate apart
    if ws is not None and bs is not None and separation(bs, ws) != "overlapping":
        digits = max(telling_digits(bs[1], ws[0]), telling_digits(bs[0], ws[1]))
    text = (f"On {cycle}, {wname} {verb} {abs(change):.1f} % in {label} against {bname}: "
            f"{_span_text(w, metric, digits)} against {_span_text(b, metric, digits)}")
    beside = _changes(w, b)
    text += f" ({beside})" if beside else ""
    if ws is None or bs is None:
        return text + f"; {NOT_RUN}, so whether the ranges separate is not known."
    return text + "; " + {
        "separated": f"the ranges separate: {bname} is better on {cycle} beyond the "
                     "plant-tolerance spread.",
        "reversed": f"the ranges separate the other way: {wname} is better on {cycle} "
                    "beyond the plant-tolerance spread.",
        "overlapping": "the ranges overlap: the difference is within the plant-tolerance "
                       "spread (not resolved)."}[separation(bs, ws)]
