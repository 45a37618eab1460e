"""How report tables write a number and a relative change."""

from __future__ import annotations

import math


def number_cell(value, digits: int = 3) -> str:
    """A table cell: ``digits`` significant digits, "-" for a missing or non-finite value."""
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "-"
    if value == 0:
        return "0"
    return f"{value:.{digits}g}"


def reduction(initial: float | None, value: float | None) -> str:
    """Table 5 wording: ``"18.7% reduction"``, ``"3.1% increase"``, ``"∞ increase"``."""
    if initial is None or value is None:
        return "-"
    if initial == 0:
        return "0.00% reduction" if value == 0 else "∞ increase"
    change = (initial - value) / abs(initial) * 100
    return f"{change:.1f}% reduction" if change >= 0 else f"{-change:.1f}% increase"
