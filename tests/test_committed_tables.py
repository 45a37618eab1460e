"""The committed result tables cannot drift from the committed stores.

Each committed store is copied (as committed: ``git show HEAD:...`` in a checkout, so a study
writing to the working copy does not matter) into a temporary folder, the tables are written
from it as ``make tables`` and ``make short-studies`` write them, and every table and every
figure's data (the CSV beside each PNG) must equal the committed file byte for byte. The
figures themselves are compared by the data they plot.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from ccdmpc.results.partial import partial_study_report
from ccdmpc.results.tables import write_tables

ROOT = Path(__file__).resolve().parents[1]

#: (store, output folder, study names, studies listed "so far") as the Makefile's targets.
TARGETS = {
    "full": ("results/studies.sqlite", "results", {}, ("plant_only",)),
    "short": ("results/studies_short.sqlite", "results/short",
              {"plant_only": "plant_only_short", "sequential": "sequential_short",
               "simultaneous": "simultaneous_short", "pareto_2obj": "pareto_2obj_short"}, ()),
}


def _in_git() -> bool:
    result = subprocess.run(["git", "rev-parse", "--is-inside-work-tree"], cwd=ROOT,
                            capture_output=True, text=True, check=False)
    return result.returncode == 0 and result.stdout.strip() == "true"


def committed(relative: str) -> bytes | None:
    """The committed bytes of ``relative`` (the working file outside a git checkout)."""
    if _in_git():
        result = subprocess.run(["git", "show", f"HEAD:{relative}"], cwd=ROOT,
                                capture_output=True, check=False)
        return result.stdout if result.returncode == 0 else None
    path = ROOT / relative
    return path.read_bytes() if path.exists() else None


def copy_committed(relative: str, folder: Path, required: bool = False) -> None:
    """Write the committed ``relative`` under ``folder`` (skip the test if ``required`` and
    it is not committed; else nothing to copy)."""
    blob = committed(relative)
    if blob is None:
        if required:
            pytest.skip(f"{relative} is not committed")
        return
    (folder / relative).parent.mkdir(parents=True, exist_ok=True)
    (folder / relative).write_bytes(blob)


def _compared(out: Path) -> list[Path]:
    """The tables, front CSVs, figure data, reports and explore outputs (front and
    compromise, the data of its figures) a tables run writes under ``out``."""
    return sorted([*(out / "tables").glob("*.md"), *(out / "tables").glob("*.csv"),
                   *(out / "figures").glob("*.csv"), *out.glob("studies.md"),
                   *out.glob("robust.md"), *(out / "explore").glob("*/front.csv"),
                   *(out / "explore").glob("*/compromise.json")])


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_tables_regenerate_exactly_from_the_committed_store(target, tmp_path, monkeypatch):
    store, out, names, so_far = TARGETS[target]
    copy_committed(store, tmp_path, required=True)
    causes = Path(out) / "causes.toml"  # what make tables cites, if committed
    copy_committed(causes.as_posix(), tmp_path)
    monkeypatch.chdir(tmp_path)  # the tables name the store by the path they are given
    write_tables(store, Path(out), names=names or None, causes=causes)
    for study in so_far:
        partial_study_report(Path(store), study, Path(out) / "tables" / f"{study}_so_far.md")
    written = _compared(Path(out))
    assert written, "the tables run wrote nothing to compare"
    for path in written:
        relative = path.as_posix()
        expected = committed(relative)
        assert expected is not None, f"{relative} is written by the tables but not committed"
        assert path.read_bytes() == expected, (
            f"{relative} differs from the committed file: run the tables target and commit")


def test_a_changed_table_is_caught(tmp_path, monkeypatch):
    """The comparison is not vacuous: one changed byte in a regenerated table differs."""
    store, out, names, _ = TARGETS["short"]
    copy_committed(store, tmp_path, required=True)
    monkeypatch.chdir(tmp_path)
    write_tables(store, Path(out), names=names)
    table = Path(out) / "tables" / "table3.md"
    table.write_text(table.read_text().replace("Table 3", "Table 3 "))
    assert table.read_bytes() != committed(table.as_posix())


def test_the_validation_page_regenerates_from_the_committed_runs(tmp_path):
    """``results/validation.md`` is what the committed ``metrics.json`` of the validation run
    and of its variants make (``make run`` writes both; the page only reads them)."""
    from ccdmpc.results.validation_report import write_validation_report

    runs_root = ROOT / "results" / "validation"
    if committed("results/validation.md") is None:
        pytest.skip("results/validation.md is not committed")
    metrics = json.loads(committed("results/validation/metrics.json"))
    runs = {"base": metrics}
    for variant in sorted(p.name for p in (runs_root / "variants").iterdir() if p.is_dir()):
        blob = committed(f"results/validation/variants/{variant}/metrics.json")
        if blob is not None:
            runs[variant] = json.loads(blob)
    page = write_validation_report(tmp_path, metrics, Path("experiments/validate_base.toml"),
                                   runs=runs)
    assert page.read_bytes() == committed("results/validation.md"), (
        "results/validation.md differs from what its committed runs make: run make run")


#: (store, study, report) of every committed one-study report, as the Makefile writes them.
STUDY_REPORTS = {"bev": ("results/bev_studies.sqlite", "bev_simultaneous",
                         "results/bev/study.md")}


@pytest.mark.parametrize("name", sorted(STUDY_REPORTS))
def test_study_reports_regenerate_exactly_from_the_committed_store(name, tmp_path, monkeypatch):
    from ccdmpc.results.study_report import write_study_report

    store, study, report = STUDY_REPORTS[name]
    copy_committed(store, tmp_path, required=True)
    monkeypatch.chdir(tmp_path)
    written = write_study_report(store, study, report)
    assert written.read_bytes() == committed(report), (
        f"{report} differs from what {store} makes: run its tables target and commit")
