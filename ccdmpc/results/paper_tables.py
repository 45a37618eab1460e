"""The paper's Tables 3-5 as Markdown: the four designs of a co-design comparison, ours
beside the published figures of the problem's :class:`~ccdmpc.problem.Reference` ("-" where
there are none)."""

from __future__ import annotations

from ccdmpc.objectives import MINIMIZED_TOTAL, objective, objective_names
from ccdmpc.problem import Reference
from ccdmpc.results.cells import number_cell, reduction
from ccdmpc.study.reader import TITLES


def _plant_names(designs: dict) -> list[str]:
    for row in designs.values():
        if row is not None:
            return list(row["design"]["plant"])
    return []


def _controller_names(designs: dict, reference: Reference | None) -> list[str]:
    if reference is not None and reference.controller_symbols:
        return list(reference.controller_symbols)
    for row in designs.values():
        if row is not None:
            return list(row["design"]["controller"])
    return []


def design_table(title: str, roles: tuple[str, ...], designs: dict, studies: dict,
                 reference: Reference | None) -> str:
    """A Table 3/4-style markdown table: ours and the published figures side by side."""
    names = _plant_names(designs)
    symbols = reference.plant_symbols if reference is not None else ()
    with_theta = len(symbols) == len(names) and bool(names)
    published = reference.designs if reference is not None else {}
    header = ["", *[f"{TITLES[r]} ({who})" for r in roles for who in ("ours", "paper")]]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]

    def row(label, ours, paper):
        cells = [label]
        for r in roles:
            cells += [ours(designs[r]) if designs[r] is not None else "-",
                      paper(published[r]) if r in published else "-"]
        lines.append("| " + " | ".join(cells) + " |")

    for k, name in enumerate(names):
        label = f"{symbols[k]} `{name}`" if with_theta else f"`{name}`"
        row(label, lambda d, n=name: number_cell(d["design"]["plant"].get(n)),
            lambda p, k=k: number_cell(p["theta"][k]) if with_theta else "-")
    controller_symbols = reference.controller_symbols if reference is not None else {}
    for k, name in enumerate(_controller_names(designs, reference)):
        symbol = controller_symbols.get(name)
        row(f"{symbol} `{name}`" if symbol else f"`{name}`",
            lambda d, n=name: number_cell(d["design"]["controller"].get(n)),
            lambda p, k=k, known=bool(symbol): number_cell(p["phi"][k]) if known else "-")
    for name in objective_names():
        row(name, lambda d, n=name: number_cell(d["metrics"].get(n)),
            lambda p, n=name: number_cell(p.get(n)))
    row("J_tot (m = 1)", lambda d: number_cell(d["metrics"].get("J_tot_m1")),
        lambda p: number_cell(p["J_tot_m1"]))
    row("J_tot (m = 4, minimized)", lambda d: number_cell(d["metrics"].get(MINIMIZED_TOTAL)),
        lambda p: "-")
    row("mean abs speed error [mph]",
        lambda d: number_cell(d["metrics"].get("mean_abs_speed_error_mph")),
        lambda p: number_cell(p["mph"]))
    row("found in generation", lambda d: str(d.get("first_generation", "-")),
        lambda p: number_cell(p["generation"]))
    lines.append("")
    for r in roles:
        study = studies["plant_only" if r == "initial" else r]
        if study.exists:
            n = len(study.members)
            lines.append(f"- {TITLES[r]}: study `{study.name}`, {n} evaluations"
                         + (" (generation 1 only)" if r == "initial" else "")
                         + f", model version `{study.record['model_version'][:12]}`, "
                         f"evaluation version `{study.record['code_version']}`.")
        else:
            lines.append(f"- {TITLES[r]}: study `{study.name}` is not in the store.")
    return "\n".join(lines) + "\n"


def reduction_table(designs: dict, reference: Reference | None) -> str:
    """Table 5: reductions against the initial design, ours and the published ones."""
    keys = (*objective_names(), "J_tot_m1")
    heads = (*(objective(n).title for n in objective_names()), "Total objective")
    header = ["", *[f"{h} ({who})" for h in heads for who in ("ours", "paper")]]
    lines = ["**Table 5. Reductions in objective function values as compared to the best "
             "initial design (ours beside the paper's).**", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    initial = designs["initial"]
    reference = reference or Reference()
    for role in ("plant_only", "sequential", "simultaneous"):
        cells = [TITLES[role]]
        for key in keys:
            ours = "-"
            if initial is not None and designs[role] is not None:
                ours = reduction(initial["metrics"].get(key), designs[role]["metrics"].get(key))
            cells += [ours, reference.reduction(role, key)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
