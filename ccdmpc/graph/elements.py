"""Vertices, external vertices and edges of a component graph (paper Tables 1 and 2).

Vertex types (storage capacitance ``C_i``):

====  ===============  ==========================================
type  ``C_i``          typical use
====  ===============  ==========================================
1     ``c``            thermal capacitance
2     ``c * x``        inductance, electrical capacitance, inertia
3     ``c(x)``         nonlinear storage (battery state of charge)
====  ===============  ==========================================

Edge types (power flow ``y_j``; ``t`` = tail state, ``h`` = head state, ``u`` = input):

====  ======================
type  ``y_j``
====  ======================
1     ``a * t``
2     ``a * h``
3     ``a * t * h``
4     ``a * t**2``
5     ``a * (t - h)``
6     ``a * t**3``
7     ``a * u * t``
8     ``a * u * t * h``
====  ======================
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.graph.nonlinear import Nonlinear

VERTEX_TYPES = (1, 2, 3)
EDGE_TYPES = (1, 2, 3, 4, 5, 6, 7, 8)
#: Edge types whose power flow carries an input ``u`` (Table 2).
INPUT_EDGE_TYPES = (7, 8)

_EXTERNAL_RE = re.compile(r"^(\d+)s$")

#: A vertex reference inside one component: ``3`` is internal vertex 3, ``"2s"`` external 2.
VertexRef = int | str


def parse_vertex_ref(ref: VertexRef) -> tuple[bool, int]:
    """Split a component-local vertex reference into ``(is_external, number)``.

    Parameters
    ----------
    ref : int or str
        ``3`` (or ``"3"``) for internal vertex 3, ``"2s"`` for external vertex 2.

    Returns
    -------
    tuple of (bool, int)
    """
    if isinstance(ref, bool):
        raise ModelDeclarationError(f"vertex reference {ref!r} must be an int or 'Ns'")
    if isinstance(ref, int):
        return False, ref
    if isinstance(ref, str):
        text = ref.strip()
        match = _EXTERNAL_RE.match(text)
        if match:
            return True, int(match.group(1))
        if text.isdigit():
            return False, int(text)
    raise ModelDeclarationError(
        f"vertex reference {ref!r} is neither an internal number (3) nor an external ('2s')"
    )


@dataclass(frozen=True)
class Vertex:
    """An energy-storing vertex of a component graph.

    Parameters
    ----------
    number : int
        Vertex number inside its component (1-based, as in the paper's tables).
    name : str
        What the state is, e.g. ``"surface_temperature"``.
    type : int
        Capacitance type 1, 2 or 3.
    capacitance : float or Nonlinear
        ``c_i`` in the unit that makes ``C_i * dx/dt`` a power in W. For type 3 a
        :class:`Nonlinear` of the vertex's own state (argument ``"self"``). Zero makes the
        vertex algebraic.
    unit : str
        Unit of the state, e.g. ``"degC"``, ``"V"``, ``"A"``, ``"rad/s"``, ``"1"``.
    """

    number: int
    name: str
    type: int
    capacitance: float | Nonlinear
    unit: str = ""

    def __post_init__(self) -> None:
        if self.type not in VERTEX_TYPES:
            raise ModelDeclarationError(
                f"vertex {self.number} ({self.name}): type {self.type} is not one of 1, 2, 3"
            )
        if self.type == 3:
            if not isinstance(self.capacitance, Nonlinear):
                raise ModelDeclarationError(
                    f"vertex {self.number} ({self.name}): a type-3 vertex needs a Nonlinear "
                    "capacitance c(x)"
                )
            if self.capacitance.arguments != ("self",):
                raise ModelDeclarationError(
                    f"vertex {self.number} ({self.name}): a type-3 capacitance takes exactly "
                    "one argument, 'self'"
                )
        elif isinstance(self.capacitance, Nonlinear):
            raise ModelDeclarationError(
                f"vertex {self.number} ({self.name}): only type-3 vertices have a nonlinear "
                "capacitance"
            )
        elif not float(self.capacitance) >= 0.0:
            raise ModelDeclarationError(
                f"vertex {self.number} ({self.name}): capacitance {self.capacitance!r} must be "
                "a finite number >= 0"
            )

    @property
    def is_algebraic(self) -> bool:
        """True when the capacitance is identically zero (an algebraic state)."""
        return not isinstance(self.capacitance, Nonlinear) and float(self.capacitance) == 0.0


@dataclass(frozen=True)
class External:
    """An external (sink) vertex ``x^s`` whose trajectory is given, not simulated.

    When a connection merges it with another component's internal vertex it disappears
    from the composed model; otherwise it stays a sink of the composed system.
    """

    number: int
    name: str
    unit: str = ""


@dataclass(frozen=True)
class Edge:
    """A power-flow edge of a component graph.

    Parameters
    ----------
    number : int
        Edge number inside its component (1-based).
    tail, head : int or str
        Vertex references, ``3`` for internal vertex 3 and ``"2s"`` for external 2.
    type : int
        Power-flow type 1..8 of Table 2.
    alpha : float or Nonlinear
        The parameter ``alpha_j`` in the unit that makes ``y_j`` a power in W.
    input : str, optional
        Input slot name for types 7 and 8 (the component instance binds it to a system
        input). A :class:`Nonlinear` alpha may also read inputs (``"input:slot"``).
    unit : str
        Unit of ``alpha`` (documentation only).
    """

    number: int
    tail: VertexRef
    head: VertexRef
    type: int
    alpha: float | Nonlinear
    input: str | None = None
    unit: str = ""

    def __post_init__(self) -> None:
        if self.type not in EDGE_TYPES:
            raise ModelDeclarationError(f"edge {self.number}: type {self.type} is not in 1..8")
        parse_vertex_ref(self.tail)
        parse_vertex_ref(self.head)
        if self.type in INPUT_EDGE_TYPES and not self.input:
            raise ModelDeclarationError(
                f"edge {self.number}: type {self.type} carries an input; name its slot"
            )
        if self.type not in INPUT_EDGE_TYPES and self.input:
            raise ModelDeclarationError(
                f"edge {self.number}: type {self.type} has no input in its power flow; "
                "read the input through a Nonlinear alpha instead"
            )
        if not isinstance(self.alpha, Nonlinear):
            value = float(self.alpha)
            if value != value or value in (float("inf"), float("-inf")):
                raise ModelDeclarationError(f"edge {self.number}: alpha must be finite")

    def input_slots(self) -> tuple[str, ...]:
        """All input slots this edge reads, in its flow or in a nonlinear alpha."""
        slots = [self.input] if self.input else []
        if isinstance(self.alpha, Nonlinear):
            slots += [a.split(":", 1)[1] for a in self.alpha.arguments if a.startswith("input:")]
        return tuple(dict.fromkeys(slots))
