"""``ccdmpc model``: counts, state names and units, and a picture of the composed graph."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ccdmpc.model.graph_model import GraphModel
from ccdmpc.model.hold_structure import HoldStructure
from ccdmpc.problem import get_problem


def describe_model(problem: str, picture: str | None = None) -> str:
    """Text description of a problem's composed model (and optionally a PNG of it)."""
    builder = get_problem(problem).build_system()
    graph = builder.compose()
    model = GraphModel(graph)
    lines = [
        f"model {graph.name}: {len(builder.instances)} component instances, "
        f"{len(builder.connections)} connections",
        f"  states: {model.n_states} internal ({model.dynamic_index.size} dynamic, "
        f"{model.algebraic_index.size} algebraic), {model.n_sinks} external (sinks)",
        f"  edges: {model.n_edges} (by type: "
        + ", ".join(f"{k}: {v}" for k, v in sorted(Counter(model.edge_types).items())) + ")",
        f"  inputs: {model.n_inputs}; design variables: {len(model.design_names)}",
        f"  nonlinear parameters: {_parameters_line(model)}",
        "",
        "dynamic states:",
    ]
    lines += [f"  {model.state_names[i]:<52} [{model.state_units[i]}]"
              for i in model.dynamic_index]
    lines.append("algebraic states:")
    lines += [f"  {model.state_names[i]:<52} [{model.state_units[i]}]"
              for i in model.algebraic_index]
    lines.append("external states (sinks):")
    lines += [f"  {s.label:<52} = {s.value if not callable(s.value) else 'profile'}"
              f" [{s.unit}]" for s in graph.sinks]
    lines.append("inputs:")
    lines += [f"  {s.name:<40} [{s.lower:g}, {s.upper:g}] {s.unit}" for s in graph.inputs]
    lines.append("design variables:")
    lines += [f"  {d.name:<40} [{d.lower:g}, {d.upper:g}] nominal {d.nominal:g}"
              for d in graph.design_variables]
    if picture:
        draw_graph(model, picture)
        lines.append(f"picture: {picture}")
    return "\n".join(lines)


def _parameters_line(model: GraphModel) -> str:
    """How the plant evaluates the state-dependent nonlinear parameters
    (docs/adding-a-problem.md, "Nonlinear functions the plant compiles")."""
    structure = model.derived("compiled_structure", HoldStructure)
    count = len(structure.state_params) + len(structure.caps)
    if count == 0:
        return "none reads a state"
    if structure.parameters_address:
        return f"{count} read a state, compiled into the plant"
    return f"{count} read a state, evaluated in Python ({structure.parameters_reason})"


def draw_graph(model: GraphModel, path: str | Path) -> Path:
    """Draw the composed graph: instances on a circle, their vertices around them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    graph = model.graph
    instances = list(dict.fromkeys(v.instance for v in graph.vertices))
    centre = {name: np.array([np.cos(a), np.sin(a)]) * 10 for name, a in
              zip(instances, np.linspace(0, 2 * np.pi, len(instances), endpoint=False),
                  strict=True)}
    pos = np.zeros((model.n_states + model.n_sinks, 2))
    for name in instances:
        idx = [i for i, v in enumerate(graph.vertices) if v.instance == name]
        for k, i in enumerate(idx):
            angle = 2 * np.pi * k / max(len(idx), 1)
            pos[i] = centre[name] + 0.9 * np.array([np.cos(angle), np.sin(angle)])
    for k, sink in enumerate(graph.sinks):
        c = centre.get(sink.instance, np.zeros(2))
        pos[model.n_states + k] = c * 1.25 + 0.3 * np.array([np.cos(k), np.sin(k)])
    fig, ax = plt.subplots(figsize=(13, 13))
    colors = {1: "tab:red", 2: "tab:blue", 3: "tab:green"}
    for e in graph.edges:
        a, b = pos[e.tail], pos[e.head]
        ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="->", lw=0.5, alpha=0.5,
                                                        color="gray"))
    for i, v in enumerate(graph.vertices):
        marker = "s" if v.is_algebraic else "o"
        ax.scatter(*pos[i], s=30, color=colors[v.type], marker=marker, zorder=3)
    ax.scatter(pos[model.n_states:, 0], pos[model.n_states:, 1], s=15, color="k", marker="x",
               zorder=3)
    for name, c in centre.items():
        ax.text(*(c * 1.12), name, fontsize=7, ha="center", va="center")
    ax.set_title(f"{graph.name}: {model.n_states} vertices (red type 1, blue type 2, green "
                 f"type 3; squares algebraic), {model.n_sinks} sinks (x), {model.n_edges} edges")
    ax.set_aspect("equal")
    ax.axis("off")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
