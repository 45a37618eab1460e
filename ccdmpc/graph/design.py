"""Design augmentation of Eq. (3): ``Psi_c C dx/dt = -M Psi Phi y``.

Design variables scale chosen capacitances and edge parameters. Each scaling is data:
*which* element (component instance, ``"capacitance"`` or ``"edge"``, number) and *how*
(a factor that is a simple function of one design variable). The diagonal matrices
``Psi_c``/``Phi_c`` and ``Psi``/``Phi`` are the products of all factors that target each
element; they are evaluated per design without rebuilding the graph.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ccdmpc.graph.errors import ModelDeclarationError


@dataclass(frozen=True)
class DesignVariable:
    """A plant design variable (continuous ``theta_c`` or discrete ``z``).

    Parameters
    ----------
    name : str
        e.g. ``"battery_heat_exchanger_size"``.
    lower, upper : float
        Bounds (Eq. 9).
    nominal : float
        Value used when the variable is not given.
    discrete : bool
        True for a topology variable ``z`` (the factor enters ``Phi`` instead of ``Psi``).
    unit : str
        Unit or meaning of the value.
    """

    name: str
    lower: float
    upper: float
    nominal: float
    discrete: bool = False
    unit: str = "1"
    description: str = ""

    def __post_init__(self) -> None:
        if not self.lower <= self.nominal <= self.upper:
            raise ModelDeclarationError(
                f"design variable {self.name!r}: nominal {self.nominal} outside "
                f"[{self.lower}, {self.upper}]"
            )


@dataclass(frozen=True)
class Proportional:
    """Factor ``gain * value``."""

    variable: str
    gain: float = 1.0

    def __call__(self, value: float) -> float:
        return self.gain * value


@dataclass(frozen=True)
class Inverse:
    """Factor ``1 / value``."""

    variable: str

    def __call__(self, value: float) -> float:
        return 1.0 / value


@dataclass(frozen=True)
class Affine:
    """Factor ``offset + slope * value`` (e.g. vehicle mass ``f2 = 1808 + 5.776 theta_6``)."""

    variable: str
    offset: float
    slope: float

    def __call__(self, value: float) -> float:
        return self.offset + self.slope * value


Factor = Proportional | Inverse | Affine


@dataclass(frozen=True)
class Scaling:
    """One entry of ``Psi_c`` (``target="capacitance"``) or ``Psi`` (``target="edge"``).

    Parameters
    ----------
    instance : str
        Component instance name, e.g. ``"battery"``.
    target : {"capacitance", "edge"}
        What is scaled.
    number : int
        Vertex number (capacitance) or edge number inside the instance.
    factor : Proportional, Inverse or Affine
        How the design variable scales it.
    """

    instance: str
    target: Literal["capacitance", "edge"]
    number: int
    factor: Factor

    def __post_init__(self) -> None:
        if self.target not in ("capacitance", "edge"):
            raise ModelDeclarationError(
                f"scaling of {self.instance}: target {self.target!r} is not 'capacitance' "
                "or 'edge'"
            )

    def label(self) -> str:
        """Short text such as ``battery.edge4``."""
        short = "c" if self.target == "capacitance" else "edge"
        return f"{self.instance}.{short}{self.number}"
