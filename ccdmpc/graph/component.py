"""A component graph: vertices, external vertices and edges, declared as data."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ccdmpc.graph.elements import Edge, External, Vertex, parse_vertex_ref
from ccdmpc.graph.errors import ModelDeclarationError
from ccdmpc.graph.nonlinear import Nonlinear


@dataclass(frozen=True)
class Component:
    """One component graph, e.g. a battery or a cooling loop (a row block of Tables 1-8).

    Parameters
    ----------
    kind : str
        Component type, e.g. ``"battery"``; several instances may share one declaration.
    vertices : tuple of Vertex
        Internal vertices numbered 1..n.
    externals : tuple of External
        External vertices numbered 1..m (written ``"1s"`` .. ``"ms"`` in edges).
    edges : tuple of Edge
        Edges numbered 1..k.
    description : str
        Where the numbers come from.
    """

    kind: str
    vertices: tuple[Vertex, ...]
    externals: tuple[External, ...]
    edges: tuple[Edge, ...]
    description: str = ""
    _vertex_by_number: dict = field(init=False, repr=False, compare=False)
    _edge_by_number: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", tuple(self.vertices))
        object.__setattr__(self, "externals", tuple(self.externals))
        object.__setattr__(self, "edges", tuple(self.edges))
        where = f"component {self.kind!r}"
        for label, items in (("vertex", self.vertices), ("external", self.externals),
                             ("edge", self.edges)):
            numbers = [item.number for item in items]
            if numbers != list(range(1, len(items) + 1)):
                raise ModelDeclarationError(
                    f"{where}: {label} numbers must be 1..{len(items)} in order, got {numbers}"
                )
        object.__setattr__(self, "_vertex_by_number", {v.number: v for v in self.vertices})
        object.__setattr__(self, "_edge_by_number", {e.number: e for e in self.edges})
        n_int, n_ext = len(self.vertices), len(self.externals)
        for edge in self.edges:
            ends = []
            for end in (edge.tail, edge.head):
                is_ext, num = parse_vertex_ref(end)
                limit = n_ext if is_ext else n_int
                if not 1 <= num <= limit:
                    raise ModelDeclarationError(
                        f"{where}, edge {edge.number}: vertex {end!r} does not exist "
                        f"({n_int} internal, {n_ext} external)"
                    )
                ends.append((is_ext, num))
            if ends[0] == ends[1]:
                raise ModelDeclarationError(f"{where}, edge {edge.number}: tail equals head")
            if isinstance(edge.alpha, Nonlinear):
                self._check_arguments(edge)

    def _check_arguments(self, edge: Edge) -> None:
        for arg in edge.alpha.arguments:
            if arg == "self":
                raise ModelDeclarationError(
                    f"component {self.kind!r}, edge {edge.number}: 'self' is only for "
                    "capacitances; use 'tail', 'head' or 'vertex:N'"
                )
            if arg.startswith(("vertex:", "external:")):
                kind, num = arg.split(":", 1)
                limit = len(self.vertices) if kind == "vertex" else len(self.externals)
                if not num.isdigit() or not 1 <= int(num) <= limit:
                    raise ModelDeclarationError(
                        f"component {self.kind!r}, edge {edge.number}: argument {arg!r} names "
                        "no vertex of this component"
                    )

    def vertex(self, number: int) -> Vertex:
        """Internal vertex by number."""
        try:
            return self._vertex_by_number[number]
        except KeyError:
            raise ModelDeclarationError(
                f"component {self.kind!r} has no vertex {number}"
            ) from None

    def edge(self, number: int) -> Edge:
        """Edge by number."""
        try:
            return self._edge_by_number[number]
        except KeyError:
            raise ModelDeclarationError(f"component {self.kind!r} has no edge {number}") from None

    def input_slots(self) -> tuple[str, ...]:
        """Every input slot read by an edge of this component."""
        slots: list[str] = []
        for edge in self.edges:
            slots += edge.input_slots()
        return tuple(dict.fromkeys(slots))

    # -- deriving variants (e.g. rectifier = inverter with edges reversed) --------------
    def with_reversed_edges(self, numbers, kind: str | None = None) -> Component:
        """A copy with the named edges' tail and head swapped (Tables 2/4 notes)."""
        wanted = set(numbers)
        for n in wanted:
            self.edge(n)
        swap = {"tail": "head", "head": "tail"}

        def reverse(edge: Edge) -> Edge:
            alpha = edge.alpha
            if isinstance(alpha, Nonlinear):  # "tail"/"head" arguments follow the ends
                alpha = replace(alpha, arguments=tuple(swap.get(a, a) for a in alpha.arguments))
            return replace(edge, tail=edge.head, head=edge.tail, alpha=alpha)

        edges = tuple(reverse(e) if e.number in wanted else e for e in self.edges)
        return replace(self, kind=kind or self.kind, edges=edges)

    def with_values(
        self,
        kind: str | None = None,
        capacitances: dict[int, float] | None = None,
        alphas: dict[int, float | Nonlinear] | None = None,
    ) -> Component:
        """A copy with some capacitances ``{vertex: c}`` and edge parameters replaced."""
        capacitances = capacitances or {}
        alphas = alphas or {}
        for n in capacitances:
            self.vertex(n)
        for n in alphas:
            self.edge(n)
        vertices = tuple(
            replace(v, capacitance=capacitances[v.number]) if v.number in capacitances else v
            for v in self.vertices
        )
        edges = tuple(
            replace(e, alpha=alphas[e.number]) if e.number in alphas else e for e in self.edges
        )
        return replace(self, kind=kind or self.kind, vertices=vertices, edges=edges)
