"""``ccdmpc tables``: the paper's Tables 3-5 and Figures 7a, 7b and Pareto plots from a store.

Designs (as in Sec. VI): see :func:`ccdmpc.study.reader.best_designs`. "Best" is the lowest
value of the objective the study's GA minimized (``J_tot_m4``, the compromise form of Eq. 4);
tables report ``J_tot`` with ``m = 1`` like the paper. The published figures of the problem
(its :class:`ccdmpc.problem.Reference`, if it has one) are printed beside ours; without one
those columns are "-". A study that is not in the store leaves its columns as "-". Pareto
plots show the non-dominated successful evaluations of the NSGA-II studies with the GA
designs marked. The store is only read (:mod:`ccdmpc.study.reader`); re-simulation is
:mod:`ccdmpc.study.trajectories`. The pieces: :mod:`ccdmpc.results.paper_tables` (Tables
3-5), :mod:`ccdmpc.results.paper_figures` (Fig. 7), :mod:`ccdmpc.results.pareto` (fronts).
"""

from __future__ import annotations

from pathlib import Path

from ccdmpc.problem import ProblemError, Reference, get_problem
from ccdmpc.results.paper_figures import figure_spider, figure_total
from ccdmpc.results.paper_tables import design_table, reduction_table
from ccdmpc.results.pareto import figure_pareto, front_csv
from ccdmpc.study.reader import best_designs, read_studies


def problem_reference(problem: str | None) -> Reference | None:
    """The published figures of ``problem`` (None if it has none or cannot be loaded)."""
    if problem is None:
        return None
    try:
        return get_problem(problem).reference
    except (ProblemError, ImportError):
        return None


def write_tables(store_path, out, names: dict | None = None,
                 reference: Reference | None = None) -> list[Path]:
    """Write ``out/tables/table{3,4,5}.md`` and ``out/figures/*.png``; returns the paths.

    ``reference``: the published figures to print beside ours (default: those of the
    stored studies' problem).
    """
    out = Path(out)
    studies = read_studies(store_path, names)
    designs = best_designs(studies)
    problem = next((s.record["problem"] for s in studies.values() if s.exists), None)
    if reference is None:
        reference = problem_reference(problem)
    tables, figures = out / "tables", out / "figures"
    tables.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    note = (f"From store `{store_path}`. Best = lowest J_tot (m = 4), the objective the GA "
            "minimizes; J_tot rows with m = 1 are what the paper reports.\n\n")
    t3 = tables / "table3.md"
    t3.write_text(note + design_table(
        "Table 3. Design variables and objective function values for the initial and "
        "plant-optimized systems.", ("initial", "plant_only"), designs, studies, reference))
    t4 = tables / "table4.md"
    t4.write_text(note + design_table(
        "Table 4. Design variables and objective function values for the sequential and "
        "simultaneous control co-design systems.", ("sequential", "simultaneous"), designs,
        studies, reference))
    t5 = tables / "table5.md"
    t5.write_text(note + reduction_table(designs, reference))
    written += [t3, t4, t5]
    weights = studies["plant_only"].weights
    written.append(figure_total(designs, reference, figures / "fig7b_total_objective.png"))
    written.append(figure_spider(designs, weights, reference,
                                 figures / "fig7a_weighted_objectives.png"))
    for role in ("pareto", "pareto_2obj"):
        study = studies[role]
        if not study.exists:
            continue
        fig = figure_pareto(study, designs, figures / f"{role}_front.png")
        csv_path = front_csv(study, tables / f"{role}_front.csv")
        written += [p for p in (fig, csv_path) if p is not None]
    return written
