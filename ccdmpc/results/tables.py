"""``ccdmpc tables``: the paper's Tables 3-5 and Figures 7a, 7b and Pareto plots from a store.

Designs (as in Sec. VI): see :func:`ccdmpc.study.reader.best_designs`. "Best" is the lowest
value of the objective the study's GA minimized (``J_tot_m4``, the compromise form of Eq. 4);
tables report ``J_tot`` with ``m = 1`` like the paper. The published figures of the problem
(its :class:`ccdmpc.problem.Reference`, if it has one) are printed beside ours; without one
those columns are "-". A study that is not in the store leaves its columns as "-". Pareto
plots show the non-dominated successful evaluations of the NSGA-II studies with the GA
designs marked. The store is only read (:mod:`ccdmpc.study.reader`); Figs. 5-6 are drawn
from the re-simulations ``ccdmpc reruns`` stored (:mod:`ccdmpc.results.run_figures`). The
pieces: :mod:`ccdmpc.results.paper_tables` (Tables 3-5), :mod:`ccdmpc.results.paper_figures`
(Fig. 7), :mod:`ccdmpc.results.pareto` (fronts and their compromise picks),
:mod:`ccdmpc.results.spread` (each figure's [min, max] over the plant-tolerance reruns
that ``ccdmpc reruns`` stored; the tables only read them).
"""

from __future__ import annotations

from pathlib import Path

from ccdmpc.problem import ProblemError, Reference, get_problem
from ccdmpc.results.cross_report import write_cross_report
from ccdmpc.results.explore import compromise as explore_compromise
from ccdmpc.results.explore import load_front, parse_weights, write_explore
from ccdmpc.results.front_report import front_lines
from ccdmpc.results.paper_figures import (
    figure_convergence,
    figure_data_path,
    figure_spider,
    figure_total,
)
from ccdmpc.results.paper_tables import design_table, reduction_table
from ccdmpc.results.pareto import compromise_table, figure_pareto, front_csv
from ccdmpc.results.run_figures import write_run_figures
from ccdmpc.results.spread import NOT_RUN, design_runs
from ccdmpc.results.studies_report import read_causes, studies_report
from ccdmpc.study.reader import DESIGNS, StoreReader, best_designs, read_studies
from ccdmpc.study.reported import RERUN_TOLERANCES as TOLERANCES
from ccdmpc.study.reported import compromise_picks


def problem_reference(problem: str | None) -> Reference | None:
    """The published figures of ``problem`` (None if it has none or cannot be loaded)."""
    if problem is None:
        return None
    try:
        return get_problem(problem).reference
    except (ProblemError, ImportError):
        return None


def write_tables(store_path, out, names: dict | None = None,
                 reference: Reference | None = None, causes: Path | None = None) -> list[Path]:
    """Write ``out/tables/table{3,4,5}.md``, ``pareto_compromise.md``, the fronts' CSVs,
    ``out/figures/*.png`` (the convergence figure and, where the store holds their
    re-simulations, Figs. 5-6, each with its data as CSV), ``out/explore/STUDY/`` for each
    NSGA-II study with a successful evaluation (what ``ccdmpc explore STUDY`` writes with
    its defaults: the front, the compromise for the manifest's weights with m = 4, the two
    trade-off figures), ``out/studies.md``
    (:mod:`ccdmpc.results.studies_report`, with the causes file ``causes``) and, with a
    robust study (role ``robust`` of ``names``) in the store, ``out/robust.md``
    (:mod:`ccdmpc.results.cross_report`); returns the paths.

    ``reference``: the published figures to print beside ours (default: those of the
    stored studies' problem). The reruns of the reported designs are read from the store's
    ``reruns`` table (``ccdmpc reruns`` writes it); where they are not there yet, the
    cells say so.
    """
    out = Path(out)
    studies = read_studies(store_path, names)
    designs = best_designs(studies)
    picks = compromise_picks(studies)
    reported = {**designs, **{role: p.row if p else None for role, p in picks.items()}}
    with StoreReader(store_path) as reader:
        runs = design_runs(reported, reader.reruns(r["key"] for r in reported.values() if r))
    if reference is None:
        reference = problem_reference(next((s.record["problem"] for s in studies.values()
                                            if s.exists), None))
    tables, figures = out / "tables", out / "figures"
    for folder in (tables, figures):
        folder.mkdir(parents=True, exist_ok=True)
    note = (f"From store `{store_path}`. Best = lowest J_tot (m = 4), the objective the GA "
            "minimizes; J_tot rows with m = 1 are what the paper reports. Each of our "
            "objectives and mean errors: the stored run, then [min, max] over it and its "
            "reruns with the plant at rtol = atol = "
            f"{', '.join(f'{t:g}' for t in TOLERANCES)} (`ccdmpc reruns`); "
            f"\"{NOT_RUN}\" where the store holds none yet. θ, φ and the generation "
            "are the stored run's.\n\n")
    t3 = tables / "table3.md"
    t3.write_text(note + design_table(
        "Table 3. Design variables and objective function values for the initial and "
        "plant-optimized systems.", ("initial", "plant_only"), designs, studies, reference,
        runs, TOLERANCES, order=(("plant_only", "initial"),)))
    t4 = tables / "table4.md"
    t4.write_text(note + design_table(
        "Table 4. Design variables and objective function values for the sequential and "
        "simultaneous control co-design systems.", ("sequential", "simultaneous"), designs,
        studies, reference, runs, TOLERANCES, order=(("simultaneous", "sequential"),)))
    t5 = tables / "table5.md"
    t5.write_text(note + reduction_table(designs, reference, runs))
    written = [t3, t4, t5]
    compromise = compromise_table(picks, runs, TOLERANCES)
    if compromise is not None:
        path = tables / "pareto_compromise.md"
        path.write_text(note + compromise)
        written.append(path)
    weights = studies["plant_only"].weights
    for figure in (figure_total(designs, reference, figures / "fig7b_total_objective.png"),
                   figure_spider(designs, weights, reference,
                                 figures / "fig7a_weighted_objectives.png"),
                   figure_convergence(studies, figures / "convergence.png")):
        written += [figure, figure_data_path(figure)]
    written += write_run_figures(store_path, studies, figures)
    for role in (r for r in ("pareto", "pareto_2obj") if studies[r].exists):
        fig = figure_pareto(studies[role], designs, figures / f"{role}_front.png")
        csv_path = front_csv(studies[role], tables / f"{role}_front.csv")
        written += [p for p in (fig, csv_path) if p is not None]
        if studies[role].unique_ok():
            front = load_front(store_path, studies[role].name)
            choice = explore_compromise(front, parse_weights(None, front), 4)
            written += write_explore(front, choice, out / "explore" / studies[role].name)
    page = out / "studies.md"
    page.write_text(studies_report(studies, {role: runs[role] for role in DESIGNS},
                                   reference, read_causes(causes), store_path,
                                   front_lines(studies, designs, runs)))
    written.append(page)
    return written + (write_cross_report(store_path, out, names) or [])
