"""The main job's runs: the validation run of a problem's base design and its variants.

:func:`run_validation` simulates the validation manifest into ``<out>/validation/`` and
every variant manifest of a folder (``experiments/validation/*.toml``: ablations,
tolerance reruns, other designs) on a pool of worker processes into
``<out>/validation/variants/<name>/``; the page is
:func:`ccdmpc.results.validation_report.write_validation_report`.
"""

from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ccdmpc.study.simulate import simulate_manifest


@dataclass(frozen=True)
class ValidationRuns:
    """The validation run's ``metrics`` and, with variants, ``runs``: ``{"base": metrics,
    name: metrics, ...}`` (None without variants)."""

    metrics: dict
    runs: dict[str, dict] | None


def run_validation(manifest: Path, out_root: Path, until_s: float | None = None,
                   variants: Path | None = None) -> ValidationRuns:
    """Run the validation manifest into ``<out_root>/validation/`` and, if given (and the
    run is not cut short), every variant manifest in the folder ``variants``."""
    out = out_root / "validation"
    simulate_manifest(manifest, out=out, until_s=until_s, progress=True)
    metrics = json.loads((out / "metrics.json").read_text())
    runs = None
    if variants is not None and until_s is None and Path(variants).is_dir():
        runs = {"base": metrics, **run_variants(Path(variants), out_root)}
    return ValidationRuns(metrics, runs)


def _run_one(manifest: str, out: str) -> str:
    from ccdmpc.study.simulate import simulate_manifest

    simulate_manifest(Path(manifest), out=Path(out), progress=False)
    return out


def run_variants(folder: Path, out_root: Path, workers: int = 2) -> dict[str, dict]:
    """Run every manifest in ``folder``; returns ``{name: metrics}`` (sorted by name)."""
    manifests = sorted(Path(folder).glob("*.toml"))
    outs = {m.stem: out_root / "validation" / "variants" / m.stem for m in manifests}
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(_run_one, str(m), str(outs[m.stem])) for m in manifests]
        for future in futures:
            future.result()
    return {name: json.loads((out / "metrics.json").read_text())
            for name, out in outs.items()}
