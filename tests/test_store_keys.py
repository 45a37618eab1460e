"""The evaluation keys of the committed stores under ``results/`` are what this code computes.

Two checks per store, neither of which reads a key back:

* every evaluation row's key is the SHA-256 of its stored parts (model version, evaluation
  version, settings hash, design), hashed here by hand as :mod:`ccdmpc.study.versions`
  documents it (canonical JSON, sorted keys, floats by ``repr``);
* for every study stored at the evaluation version this environment has, the settings hash
  is recomputed from its manifest (the committed file, whose text must be the stored one)
  and the model version from its problem, and the key of each member evaluation is
  recomputed from those, not from the stored parts.

A refactor that renames a settings field, reorders what a hash reads or changes a default
fails here.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STORES = sorted((ROOT / "results").rglob("*.sqlite"))


def read_only(path: Path) -> sqlite3.Connection:
    return sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)


def key_by_hand(model: str, code: str, settings: str, design: dict) -> str:
    """The evaluation key as documented: SHA-256 of canonical JSON of its five parts."""
    document = {"model": model, "code": code, "settings": settings,
                "plant": {k: float(v) for k, v in design["plant"].items()},
                "controller": {k: float(v) for k, v in design["controller"].items()}}
    text = json.dumps(document, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def test_there_are_committed_stores():
    assert STORES, "no store under results/"


@pytest.mark.parametrize("store", STORES, ids=lambda p: p.name)
def test_every_stored_key_is_the_hash_of_its_stored_parts(store):
    with read_only(store) as db:
        rows = db.execute("SELECT key, model_version, code_version, settings_hash, design "
                          "FROM evaluations").fetchall()
    assert rows
    wrong = [key for key, model, code, settings, design in rows
             if key_by_hand(model, code, settings, json.loads(design)) != key]
    assert not wrong, f"{len(wrong)} of {len(rows)} keys differ, e.g. {wrong[0]}"


def current_studies():
    """``(store, study name, manifest path, manifest text)`` of every stored study at this
    environment's evaluation version."""
    from ccdmpc.study.versions import evaluation_version

    found = []
    for store in STORES:
        with read_only(store) as db:
            found += [(store, *row) for row in db.execute(
                "SELECT name, manifest_path, manifest_text FROM studies WHERE code_version = ?",
                (evaluation_version(),))]
    return found


def test_keys_of_current_studies_are_recomputed_from_their_manifests():
    from ccdmpc.study.study_manifest import load_study_manifest
    from ccdmpc.study.versions import evaluation_version, model_version

    studies = current_studies()
    if not studies:
        pytest.skip(f"no committed study at evaluation version {evaluation_version()}")
    checked = 0
    for store, name, manifest_path, text in studies:
        path = ROOT / manifest_path
        assert path.read_text() == text, f"{manifest_path} is not the text study {name} ran"
        manifest = load_study_manifest(path)
        settings, model = manifest.settings_hash(), model_version(manifest.problem)
        with read_only(store) as db:
            rows = db.execute("SELECT e.key, e.design FROM study_members m JOIN evaluations e "
                              "ON e.key = m.key WHERE m.study = ?", (name,)).fetchall()
        if not rows:  # begun, no generation stored yet: nothing to recompute
            continue
        for key, design in rows:
            assert key_by_hand(model, evaluation_version(), settings,
                               json.loads(design)) == key, (store.name, name, key)
            checked += 1
    assert checked
