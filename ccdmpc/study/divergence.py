"""Where a run and its rerun part: the first time each state and input differs by more than
a fraction of its range, and how the difference grows.

Both runs are of one design with the same controller time step, so they record their states
and inputs at the same hold boundaries; only the plant's tolerance differs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Departure:
    """The first time a signal of a rerun differs from the run by more than the threshold."""

    name: str
    kind: str  # "state" or "input"
    time_s: float
    difference: float  # |rerun - run| at that time, in the signal's unit
    scale: float  # the range the threshold is a fraction of


def signal_scales(states: np.ndarray, input_lower: np.ndarray,
                  input_upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each state's range over the run (max - min, at least 1e-12) and each input's bounds."""
    state_range = np.maximum(states.max(axis=0) - states.min(axis=0), 1e-12)
    return state_range, np.maximum(np.asarray(input_upper) - np.asarray(input_lower), 1e-12)


def departures(times_s: np.ndarray, run: tuple[np.ndarray, np.ndarray],
               rerun: tuple[np.ndarray, np.ndarray], names: tuple[tuple[str, ...], ...],
               scales: tuple[np.ndarray, np.ndarray], threshold: float = 1e-3
               ) -> list[Departure]:
    """Every state and input that departs, earliest first.

    Parameters
    ----------
    times_s : ndarray (k,)
        The hold boundaries both runs share.
    run, rerun : (states (k, n_x), inputs (k - 1, n_u))
    names : (state names, input names)
    scales : (state ranges, input ranges), see :func:`signal_scales`
    threshold : float
        Fraction of the range that counts as a departure.
    """
    k = min(len(run[0]), len(rerun[0]), len(times_s))
    out = []
    for kind, a, b, labels, scale, t in (
            ("state", run[0][:k], rerun[0][:k], names[0], scales[0], times_s[:k]),
            ("input", run[1][:k - 1], rerun[1][:k - 1], names[1], scales[1], times_s[:k - 1])):
        diff = np.abs(np.asarray(a) - np.asarray(b))
        over = diff > threshold * scale
        for j in np.flatnonzero(over.any(axis=0)):
            i = int(np.argmax(over[:, j]))
            out.append(Departure(labels[j], kind, float(t[i]), float(diff[i, j]),
                                 float(scale[j])))
    return sorted(out, key=lambda d: (d.time_s, d.kind != "input", d.name))


def growth(times_s: np.ndarray, run: np.ndarray, rerun: np.ndarray,
           checkpoints_s: tuple[float, ...]) -> list[float]:
    """The largest |rerun - run| of one signal up to each checkpoint time."""
    k = min(len(run), len(rerun), len(times_s))
    diff = np.abs(np.asarray(run[:k]) - np.asarray(rerun[:k]))
    return [float(diff[times_s[:k] <= t].max(initial=0.0)) for t in checkpoints_s]
