"""The composed, flat graph: pure data that a numeric model is frozen from."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

from ccdmpc.graph.design import DesignVariable, Scaling
from ccdmpc.graph.nonlinear import Nonlinear


@dataclass(frozen=True)
class VertexInfo:
    """One internal vertex of the composed system."""

    label: str
    instance: str
    number: int
    type: int
    capacitance: float | Nonlinear
    unit: str
    initial: float = 0.0

    @property
    def is_algebraic(self) -> bool:
        """True for a zero capacitance."""
        return not isinstance(self.capacitance, Nonlinear) and float(self.capacitance) == 0.0


@dataclass(frozen=True)
class SinkSpec:
    """An external vertex that stayed external: its trajectory is given."""

    label: str
    instance: str
    number: int
    unit: str
    value: float | Callable[[float], float]


@dataclass(frozen=True)
class InputSpec:
    """A system input with bounds (used by controllers) and a nominal value."""

    name: str
    lower: float
    upper: float
    nominal: float
    unit: str = "1"
    description: str = ""


@dataclass(frozen=True)
class ComposedEdge:
    """A surviving edge, with tail/head as indices into ``z = [x, x_s]``."""

    label: str
    instance: str
    number: int
    type: int
    tail: int
    head: int
    alpha: float | Nonlinear
    input: int
    alpha_arguments: tuple[tuple[str, int], ...]
    connection: int | None

    def with_indices(self, fix: Callable[[int], int]) -> ComposedEdge:
        """Copy with provisional (negative) sink indices replaced."""
        args = tuple((k, fix(i)) if k == "state" else (k, i) for k, i in self.alpha_arguments)
        return replace(self, tail=fix(self.tail), head=fix(self.head), alpha_arguments=args)


@dataclass(frozen=True)
class ComposedGraph:
    """A whole system after composition (no numerics yet)."""

    name: str
    vertices: tuple[VertexInfo, ...]
    sinks: tuple[SinkSpec, ...]
    edges: tuple[ComposedEdge, ...]
    inputs: tuple[InputSpec, ...]
    design_variables: tuple[DesignVariable, ...]
    capacitance_scalings: dict[int, tuple[Scaling, ...]]
    edge_scalings: dict[int, tuple[Scaling, ...]]
    connections: tuple

    def vertex_index(self, label: str) -> int:
        """Index of the vertex called ``label`` (``"instance.name"``)."""
        for i, v in enumerate(self.vertices):
            if v.label == label:
                return i
        raise KeyError(f"no vertex {label!r} in {self.name}")

    def vertex_of(self, instance: str, number: int) -> int:
        """Index of internal vertex ``number`` of ``instance``."""
        for i, v in enumerate(self.vertices):
            if v.instance == instance and v.number == number:
                return i
        raise KeyError(f"no vertex {instance}.{number} in {self.name}")

    def edge_of(self, instance: str, number: int) -> int:
        """Index of the surviving edge ``number`` of ``instance``."""
        for j, e in enumerate(self.edges):
            if e.instance == instance and e.number == number:
                return j
        raise KeyError(f"edge {instance}.e{number} does not survive in {self.name}")

    def input_index(self, name: str) -> int:
        """Index of input ``name``."""
        for k, spec in enumerate(self.inputs):
            if spec.name == name:
                return k
        raise KeyError(f"no input {name!r} in {self.name}")
