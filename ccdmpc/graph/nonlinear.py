"""Nonlinear edge parameters and capacitances with analytic derivatives.

A :class:`Nonlinear` is a scalar function of a few named quantities together with its
gradient. Argument names are resolved when a system is composed:

``"self"``
    the vertex's own state (type-3 capacitances only);
``"tail"``, ``"head"``
    the states at the edge's tail and head *after* composition;
``"vertex:N"``
    internal vertex N of the component that declares the edge;
``"external:N"``
    external vertex N of that component (after composition: whatever it was merged with);
``"input:SLOT"``
    the system input bound to the component's input slot ``SLOT``.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_PREFIXES = ("vertex:", "external:", "input:")


@dataclass(frozen=True)
class Nonlinear:
    """A scalar nonlinear parameter ``alpha(args)`` with its analytic gradient.

    Parameters
    ----------
    name : str
        Human-readable name, e.g. ``"76 * open_circuit_voltage(soc)"``.
    function : callable
        ``function(*args) -> float``.
    gradient : callable
        ``gradient(*args) -> sequence of float``, one partial derivative per argument.
    arguments : tuple of str
        Names of the arguments, see the module docstring.
    """

    name: str
    function: Callable[..., float]
    gradient: Callable[..., tuple[float, ...]]
    arguments: tuple[str, ...]

    def __post_init__(self) -> None:
        from ccdmpc.graph.errors import ModelDeclarationError

        if not self.arguments:
            raise ModelDeclarationError(f"nonlinear parameter {self.name!r} takes no argument")
        for arg in self.arguments:
            if arg in ("self", "tail", "head"):
                continue
            if not arg.startswith(_PREFIXES) or not arg.split(":", 1)[1]:
                raise ModelDeclarationError(
                    f"nonlinear parameter {self.name!r}: argument {arg!r} is not 'self', "
                    "'tail', 'head', 'vertex:N', 'external:N' or 'input:SLOT'"
                )

    def value_and_gradient(self, *args: float) -> tuple[float, np.ndarray]:
        """Evaluate the parameter and its gradient at ``args``."""
        value = float(self.function(*args))
        grad = np.asarray(self.gradient(*args), dtype=float).reshape(-1)
        return value, grad


def offset_sigmoid(x):
    """``f_sig(x) = 2 / (1 + exp(-x)) - 1`` (supplement Eq. 2), a smooth sign, = tanh(x/2).

    A float for a scalar, an array (elementwise) for an array.
    """
    if isinstance(x, np.ndarray):
        return np.tanh(0.5 * x)
    return math.tanh(0.5 * x)


def scalar_offset_sigmoid(x: float) -> float:
    """:func:`offset_sigmoid` of a float only (the same operations): compilable by numba."""
    return math.tanh(0.5 * x)


def scalar_offset_sigmoid_derivative(x: float) -> float:
    """:func:`offset_sigmoid_derivative` of a float only: compilable by numba."""
    t = math.tanh(0.5 * x)
    return 0.5 * (1.0 - t * t)


def offset_sigmoid_derivative(x):
    """Derivative of :func:`offset_sigmoid` (elementwise for an array)."""
    if isinstance(x, np.ndarray):
        t = np.tanh(0.5 * x)
        return 0.5 * (1.0 - t * t)
    t = math.tanh(0.5 * x)
    return 0.5 * (1.0 - t * t)


def _checked_table(x, y) -> tuple[np.ndarray, np.ndarray]:
    """Breakpoints and values as float arrays, validated."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size < 2:
        raise ValueError("table needs two 1-D arrays of equal length >= 2")
    if np.any(np.diff(x) <= 0):
        raise ValueError("table breakpoints must be strictly increasing")
    return x, y


class SmoothTable:
    """A 1-D table interpolated by PCHIP, constant (slope 0) outside its breakpoints.

    PCHIP keeps the data's monotonicity (no overshoot between breakpoints) and is C^1 inside
    the table. The piecewise-cubic coefficients come from :class:`scipy.interpolate.
    PchipInterpolator`; scalar evaluation is plain Python (bisection and Horner), about 20x
    faster than calling the scipy object on a scalar. ``value`` and ``slope`` are that
    evaluation as scalar closures over tuples, which numba can compile: a problem's
    function that calls them can be compiled into the plant (:mod:`ccdmpc.graph.jitable`).

    Parameters
    ----------
    x, y : array_like
        Strictly increasing breakpoints and values.
    """

    def __init__(self, x, y) -> None:
        from scipy.interpolate import PchipInterpolator

        self.x, self.y = _checked_table(x, y)
        spline = PchipInterpolator(self.x, self.y, extrapolate=False)
        self._coef = spline.c.T.tolist()  # per interval: c3, c2, c1, c0
        self._breaks = self.x.tolist()
        self.lower, self.upper = self._breaks[0], self._breaks[-1]
        self._first, self._last = float(self.y[0]), float(self.y[-1])
        self.value, self.slope = _table_functions(tuple(self._breaks),
                                                  tuple(tuple(c) for c in self._coef),
                                                  self._first, self._last)

    def __call__(self, x):
        if isinstance(x, np.ndarray):
            return self._evaluate_array(x)
        return self.value(x)

    def _evaluate_array(self, x: np.ndarray) -> np.ndarray:
        """:meth:`__call__` elementwise (the same operations, so the same numbers)."""
        if getattr(self, "_arrays", None) is None:
            self._arrays = (np.asarray(self._breaks), *np.asarray(self._coef).T.copy())
        breaks, c0, c1, c2, c3 = self._arrays
        i = np.clip(np.searchsorted(breaks, x, side="right") - 1, 0, len(self._coef) - 1)
        dx = x - breaks[i]
        out = ((c0[i] * dx + c1[i]) * dx + c2[i]) * dx + c3[i]
        out = np.where(x <= self.lower, self._first, out)
        return np.where(x >= self.upper, self._last, out)

    def derivative(self, x: float) -> float:
        """d(value)/dx; 0 outside the table."""
        return self.slope(x)


def _table_functions(breaks: tuple, coef: tuple, first: float, last: float):
    """A table's value and slope as scalar closures over tuples: plain Python, and
    compilable by numba (:mod:`ccdmpc.graph.jitable`), so that a problem's jitable
    functions may call them (``SmoothTable.value`` / ``SmoothTable.slope``)."""
    lower, upper, n_last = breaks[0], breaks[-1], len(coef) - 1

    def value(x):
        if x <= lower:
            return first
        if x >= upper:
            return last
        # strictly inside: the interval index needs no clamping
        i = bisect_right(breaks, x) - 1
        c = coef[i]
        dx = x - breaks[i]
        return ((c[0] * dx + c[1]) * dx + c[2]) * dx + c[3]

    def slope(x):
        if x < lower or x > upper:
            return 0.0
        i = min(max(bisect_right(breaks, x) - 1, 0), n_last)
        c = coef[i]
        dx = x - breaks[i]
        return (3.0 * c[0] * dx + 2.0 * c[1]) * dx + c[2]

    return value, slope
