"""Drive cycles: two-column CSV files ``time_s,speed_mps`` (the project ships UDDS)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

MPS_TO_MPH = 2.2369362920544


class CycleError(ValueError):
    """A drive-cycle file is missing or malformed (the message names file and problem)."""


@dataclass(frozen=True)
class DriveCycle:
    """A speed reference over time, linearly interpolated.

    Attributes
    ----------
    name : str
    time_s : ndarray
        Strictly increasing sample times, s (starting at 0).
    speed_mps : ndarray
        Vehicle speed, m/s (finite, >= 0).
    """

    name: str
    time_s: np.ndarray
    speed_mps: np.ndarray

    @classmethod
    def from_csv(cls, path: str | Path) -> DriveCycle:
        """Read and validate a cycle file."""
        path = Path(path)
        if not path.is_file():
            raise CycleError(f"{path}: drive-cycle file not found")
        try:
            with path.open(newline="") as handle:
                rows = list(csv.reader(handle))
        except (OSError, UnicodeDecodeError) as exc:
            raise CycleError(f"{path}: cannot read drive cycle ({exc})") from None
        if not rows:
            raise CycleError(f"{path}: empty drive-cycle file")
        header = [h.strip() for h in rows[0]]
        if header != ["time_s", "speed_mps"]:
            got = ",".join(header)
            raise CycleError(f"{path}: columns must be 'time_s,speed_mps', got {got!r}")
        times, speeds = [], []
        for line_no, row in enumerate(rows[1:], start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != 2:
                raise CycleError(f"{path}, line {line_no}: expected 2 values, got {len(row)}")
            try:
                times.append(float(row[0]))
                speeds.append(float(row[1]))
            except ValueError:
                raise CycleError(f"{path}, line {line_no}: non-numeric value {row!r}") from None
        t, v = np.array(times), np.array(speeds)
        if t.size < 2:
            raise CycleError(f"{path}: a drive cycle needs at least two samples")
        if not np.all(np.isfinite(t)) or not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~(np.isfinite(t) & np.isfinite(v)))[0]) + 2
            raise CycleError(f"{path}, line {bad}: non-finite time or speed")
        if np.any(np.diff(t) <= 0):
            bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 3
            raise CycleError(f"{path}, line {bad}: time_s must be strictly increasing")
        if np.any(v < 0):
            bad = int(np.flatnonzero(v < 0)[0]) + 2
            raise CycleError(f"{path}, line {bad}: speed_mps must be >= 0")
        return cls(path.stem, t, v)

    @classmethod
    def builtin(cls, name: str = "udds") -> DriveCycle:
        """A cycle shipped with the package (``"udds"``)."""
        ref = resources.files("ccdmpc") / "data" / "cycles" / f"{name}.csv"
        with resources.as_file(ref) as path:
            if not Path(path).is_file():
                raise CycleError(f"no built-in drive cycle {name!r}")
            return cls.from_csv(path)

    @property
    def duration_s(self) -> float:
        """Last sample time minus first, s."""
        return float(self.time_s[-1] - self.time_s[0])

    def speed(self, t) -> np.ndarray:
        """Reference speed at time(s) ``t``, m/s (held at the ends)."""
        return np.interp(t, self.time_s, self.speed_mps)
