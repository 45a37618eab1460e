"""What a problem's nonlinear functions may call so that numba can compile them too.

A :class:`ccdmpc.graph.Nonlinear`'s function is plain Python and always runs as Python. When
every state-dependent one is written in numba's nopython subset (float arithmetic,
:mod:`math`, tuples, module-level numbers, calls to other such functions, and the
closures :class:`ccdmpc.graph.nonlinear.SmoothTable` hands out), the plant also compiles
them into its right-hand side (:mod:`ccdmpc.model.compiled_parameters`); otherwise it calls
them in Python, as before.

This module adds what such functions need beyond numba's own support:
``bisect.bisect_right`` on a tuple or an array (the table lookups).
"""

from __future__ import annotations

import bisect

from numba.extending import overload


@overload(bisect.bisect_right)
def _bisect_right(a, x):
    """``bisect.bisect_right(a, x)`` in compiled code: the same index as Python's."""

    def implementation(a, x):
        lo, hi = 0, len(a)
        while lo < hi:
            mid = (lo + hi) // 2
            if x < a[mid]:
                hi = mid
            else:
                lo = mid + 1
        return lo

    return implementation


__all__: list[str] = []
