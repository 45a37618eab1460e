"""What each term of Eq. (4) weighs in a design's minimized total, ``J_tot`` with m = 4.

With m = 4 the largest objective outweighs the others by far, so the shares
``w_i J_i^4 / sum_k w_k J_k^4`` say which objective a GA minimizing ``J_tot_m4`` was in
effect minimizing at a design: the first part of why it chose the controller it did. The
weights are the study's own, read from the manifest text the store keeps.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping

from ccdmpc.objectives import MINIMIZED_TOTAL
from ccdmpc.objectives.objective import TOTALS
from ccdmpc.problem import get_problem
from ccdmpc.study.manifest_tables import objective_settings_from_table


def study_weights(record: Mapping) -> dict[str, float] | None:
    """The Eq. (4) weights ``w_i`` of a stored study (``record``: its ``studies`` row), from
    its manifest's ``[objectives]`` table; None if the stored text cannot give them."""
    try:
        table = tomllib.loads(record.get("manifest_text") or "").get("objectives", {})
        module = get_problem(record["problem"]).objectives_module
        settings = objective_settings_from_table(table, str(record.get("manifest_path")),
                                                 module)
    except (tomllib.TOMLDecodeError, ValueError, KeyError, TypeError):
        return None
    return dict(settings.weights)


def term_shares(metrics: Mapping, weights: Mapping[str, float],
                exponent: int = TOTALS[MINIMIZED_TOTAL]) -> dict[str, float] | None:
    """Each objective's share ``w_i J_i^m / sum_k w_k J_k^m`` of a run's ``metrics`` (None
    if an objective is missing or not finite, or the total is 0)."""
    terms = {}
    for name, weight in weights.items():
        value = metrics.get(name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return None
        terms[name] = weight * float(value) ** exponent
    total = sum(terms.values())
    if not total > 0:
        return None
    return {name: term / total for name, term in terms.items()}
