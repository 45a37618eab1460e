"""The documents a user reads: a short README, and tracked files that stand on their own.

* README.md has at most 220 lines, none longer than 100 characters, and every document it
  links to exists.
* No tracked text file refers to notes that are not published with the project.
* The word for one invocation of ``ccdmpc optimize`` is reserved for the store's table of
  invocations: only the files that implement, test or document that table use it.

The names looked for are assembled from parts, so that this file does not match itself.
"""

from __future__ import annotations

import re
import subprocess
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

README_MAX_LINES = 220
README_MAX_WIDTH = 100

#: Names of notes that are not part of the repository.
UNPUBLISHED_NOTES = ("-".join(("NUMERICS", "PROBE")), "-".join(("READING", "NOTES")),
                     "-".join(("TABLE", "AUDIT")), "/".join(("..", "shared")))

#: The store's table of invocations (``ccdmpc/study/store_schema.py``) and its word.
INVOCATION_WORD = re.compile(r"\b" + "sess" + r"ions?\b", re.IGNORECASE)

#: The files that implement, test or document that table, and only those.
INVOCATION_TABLE_FILES = frozenset({
    "ccdmpc/study/optimize.py",
    "ccdmpc/study/population.py",
    "ccdmpc/study/status.py",
    "ccdmpc/study/store.py",
    "ccdmpc/study/store_export.py",
    "ccdmpc/study/store_prune.py",
    "ccdmpc/study/store_queries.py",
    "ccdmpc/study/store_schema.py",
    "docs/long-runs.md",
    "tests/study/study_helpers.py",
    "tests/study/test_rerun_spread.py",
    "tests/study/test_store_export.py",
    "tests/study/test_store_prune.py",
    "tests/study/test_study_resume.py",
    "tests/study/test_study_runs.py",
    "tests/study/test_study_status.py",
    "tests/study/test_study_report.py",
    "tests/study/test_study_store.py",
    "tests/study/test_study_tables.py",
    "tests/study/test_worker_loss.py",
    "tests/test_objective_modules.py",
    # the stores' text exports: the rows of that table, as data
    "results/bev_studies.jsonl",
    "results/studies.jsonl",
})


@cache
def tracked_text_files() -> dict[str, str]:
    """Every tracked file that is text (no NUL byte, valid UTF-8), by path, with its text."""
    try:
        listing = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                                 check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.skip(f"not a git checkout: {exc}")
    texts = {}
    for name in listing.decode().split("\0"):
        path = ROOT / name
        if not name or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data:
            continue
        try:
            texts[name] = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
    return texts


def test_the_readme_is_short_and_narrow():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"
    wide = [f"{k}: {len(line)}" for k, line in enumerate(lines, 1)
            if len(line) > README_MAX_WIDTH]
    assert not wide, f"README.md lines over {README_MAX_WIDTH} characters: {wide}"


def test_the_readme_links_to_documents_that_exist():
    text = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)#\s]+)[^)]*\)", text)
    local = [t for t in targets if "://" not in t]
    assert any(t.startswith("docs/") for t in local), "README.md links to no document"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"


def test_no_tracked_file_refers_to_unpublished_notes():
    found = [f"{name}:{k}: {line.strip()[:80]}"
             for name, text in tracked_text_files().items()
             for k, line in enumerate(text.splitlines(), 1)
             if any(note in line for note in UNPUBLISHED_NOTES)]
    assert not found, "references to unpublished notes:\n" + "\n".join(found)


def test_the_invocation_word_is_only_the_store_table():
    found = [f"{name}:{k}: {line.strip()[:80]}"
             for name, text in tracked_text_files().items()
             if name not in INVOCATION_TABLE_FILES
             for k, line in enumerate(text.splitlines(), 1)
             if INVOCATION_WORD.search(line)]
    assert not found, ("the store's invocation table's word outside its files:\n"
                       + "\n".join(found))


def test_the_allow_list_names_tracked_files():
    """An allow-list entry for a file that is gone or renamed would hide nothing; drop it."""
    missing = sorted(INVOCATION_TABLE_FILES - set(tracked_text_files()))
    assert not missing, f"not tracked: {missing}"
