"""Fixtures of the co-design study tests: toy manifests and a closed-loop counter."""

from __future__ import annotations

from pathlib import Path

import pytest
from study_helpers import BASE, merge, to_toml


@pytest.fixture
def manifest(tmp_path):
    """``manifest(changes=None, name="m.toml", folder=tmp_path) -> path`` of a toy study."""

    def make(changes: dict | None = None, name: str = "m.toml", folder: Path | None = None):
        folder = folder or tmp_path
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / name
        path.write_text(to_toml(merge(BASE, changes or {})))
        return path

    return make


@pytest.fixture
def count_runs(monkeypatch):
    """Count closed loops actually simulated in this process (serial executor)."""
    import ccdmpc.study.worker as worker

    calls = []
    real = worker.evaluate_design

    def counting(problem, design, *args, **kwargs):
        calls.append((problem, dict(design)))
        return real(problem, design, *args, **kwargs)

    monkeypatch.setattr(worker, "evaluate_design", counting)
    return calls
