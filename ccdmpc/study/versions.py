"""Versions and hashes that decide whether a stored evaluation may be reused.

* **model version** - SHA-256 of the composed model's *content*: every vertex (type,
  capacitance, initial condition), sink, edge (type, ends, parameter), input (bounds,
  nominal), design variable (bounds), scaling and connection of ``build_system().compose()``
  and every field of the problem's ``control_spec()``. Names of classes and modules, file
  bytes and free text (``description``, ``reason``) are not part of it, so a refactor or a
  comment in the problem package leaves it unchanged. A nonlinear parameter (a function) is
  hashed by its name, its arguments and its *values and gradients* on the fixed grid
  :data:`GRID` (every argument combination for up to two arguments), each written to 12
  significant digits; a callable sink or design factor by its values on the same grid. Data
  tables (CSV curves) enter through these values.
* **evaluation version** (stored in the ``code_version`` columns) - the declared
  :data:`EVALUATION_VERSION`, bumped by hand whenever the numbers an evaluation produces
  change (guarded by ``tests/test_golden_evaluation.py``), plus the Python major.minor and
  the numpy, scipy, cvxpy, clarabel and numba versions. Refactoring ``ccdmpc`` leaves it
  unchanged; a numerics change or a dependency upgrade changes it.
* **settings hash** - SHA-256 of the manifest settings an evaluation depends on: problem,
  cycle (name and samples; for a manifest with several cycles, instead, each cycle's name,
  samples and weight in order), ``until_s``, controller settings other than the design
  variables, plant (integrator) settings, objective settings and the per-evaluation limits
  (``max_mpc_failures``, ``wall_time_limit_s``).
* **evaluation key** - SHA-256 of (model version, evaluation version, settings hash,
  design): the design is every plant value and every controller value, as exact floats.

Hashes are over canonical JSON (sorted keys, floats written exactly by ``repr``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import platform
import re
from collections.abc import Mapping
from functools import lru_cache
from importlib import metadata

import numpy as np

#: Declared version of the evaluation numerics. Bump it (and re-pin the golden values of
#: ``tests/test_golden_evaluation.py``) whenever a change can alter any stored evaluation's
#: numbers: the model layer, linearization, MPC, closed loop, objectives, integrator
#: settings' meaning, default settings that manifests do not pin. Never for a refactor.
EVALUATION_VERSION = "12"

#: Numeric dependencies whose versions are part of the evaluation version.
DEPENDENCIES = ("numpy", "scipy", "cvxpy", "clarabel", "numba")

#: Arguments at which nonlinear parameters are evaluated for the model version: the unit
#: interval in steps of 0.02 (SOC, throttle, duty) and +- 0.01 ... 20000 (speeds in rad/s,
#: distances in m, temperatures in K, currents), 4 points per decade.
GRID = tuple(sorted({round(k * 0.02, 2) for k in range(51)}
                    | {s * float(f"{m}e{e}") for s in (-1.0, 1.0) for e in range(-2, 5)
                       for m in (1, 1.8, 3.2, 5.6)}
                    | {20000.0, -20000.0, 0.0}))
#: Grid for parameters of three or more arguments (the product of GRID would be too big).
COARSE_GRID = (-1000.0, -30.0, -1.0, 0.0, 0.1, 0.5, 0.9, 1.0, 3.0, 100.0, 300.0, 3000.0)
#: Free-text fields that document a declaration and do not change what it computes.
DOCUMENTATION_FIELDS = frozenset({"description", "reason"})


def _number(value) -> str:
    """``value`` to 12 significant digits (robust to last-bit differences between libms)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "not a number"
    return f"{v:.12g}"


def _sampled(function, n_args: int, with_gradient=None) -> str:
    """SHA-256 of ``function`` (and ``with_gradient``) over the grid of ``n_args`` args."""
    grid = GRID if n_args <= 2 else COARSE_GRID
    h = hashlib.sha256()
    with np.errstate(all="ignore"):
        for args in itertools.product(grid, repeat=n_args):
            parts = []
            for fun in (function, with_gradient):
                if fun is None:
                    continue
                try:
                    value = np.asarray(fun(*args), dtype=float).reshape(-1)
                    parts.append(",".join(_number(v) for v in value))
                except Exception:  # a domain error is part of the function's content
                    parts.append("error")
            h.update((";".join(parts) + "\n").encode())
    return h.hexdigest()


def _n_arguments(function) -> int:
    import inspect

    try:
        params = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):
        return 1
    return max(1, sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
                      and p.default is p.empty for p in params))


def canonical(value):
    """A JSON-able, deterministic picture of a declaration object's content."""
    from ccdmpc.graph.nonlinear import Nonlinear
    from ccdmpc.objectives.settings import ObjectiveSettings

    if isinstance(value, ObjectiveSettings):  # as its manifest table: w_st, w_sc, ...
        return canonical(value.table())
    if isinstance(value, Nonlinear):
        n = len(value.arguments)
        return {"nonlinear": value.name, "arguments": list(value.arguments),
                "values": _sampled(value.function, n, value.gradient)}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value)
               if f.name not in DOCUMENTATION_FIELDS}
        if callable(value):  # e.g. a design factor: what it computes, not its class
            out["values"] = _sampled(value, _n_arguments(value))
        return out
    if isinstance(value, Mapping):
        return {str(k): canonical(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        return [canonical(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return repr(v) if not math.isfinite(v) else v
    if value is None or isinstance(value, str):
        return value
    if callable(value):
        return {"callable": _sampled(value, _n_arguments(value))}
    return re.sub(r" at 0x[0-9a-fA-F]+", "", repr(value))  # no memory addresses


def digest(value) -> str:
    """SHA-256 hex digest of ``value``'s canonical JSON."""
    text = json.dumps(canonical(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


_MODEL_VERSIONS: dict[int, tuple[object, str]] = {}


def model_version(problem: str) -> str:
    """Hash of the composed model's content and its control spec (see the module doc);
    computed once per composed problem (sampling the nonlinear parameters takes ~0.5 s)."""
    from ccdmpc.study.evaluate import composed_problem

    composed = composed_problem(problem)
    cached = _MODEL_VERSIONS.get(id(composed))
    if cached is None or cached[0] is not composed:
        cached = (composed, digest({"graph": composed.graph, "control_spec": composed.spec}))
        _MODEL_VERSIONS[id(composed)] = cached
    return cached[1]


def dependency_versions() -> dict[str, str | None]:
    """Python major.minor and the versions of :data:`DEPENDENCIES` (None: not installed)."""
    deps: dict[str, str | None] = {"python": ".".join(platform.python_version_tuple()[:2])}
    for name in DEPENDENCIES:
        try:
            deps[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            deps[name] = None
    return deps


@lru_cache(maxsize=1)
def evaluation_version() -> str:
    """:data:`EVALUATION_VERSION` + the numeric dependency versions, readable, e.g.
    ``3+python3.12+numpy2.2.1+scipy1.15.1+cvxpy1.6.0+clarabel0.10.0+numba0.61.0``."""
    return "+".join([EVALUATION_VERSION] + [f"{k}{v}" for k, v in dependency_versions().items()])


#: The store's name for the evaluation version (its ``code_version`` columns).
code_version = evaluation_version


def cycle_digest(cycle) -> dict:
    """Name and a hash of the samples of a drive cycle."""
    return {"name": cycle.name, "samples": digest([np.asarray(cycle.time_s, float),
                                                   np.asarray(cycle.speed_mps, float)])}


def evaluation_key(model: str, code: str, settings: str, plant: Mapping[str, float],
                   controller: Mapping[str, float]) -> str:
    """The cache key of one evaluation."""
    return digest({"model": model, "code": code, "settings": settings,
                   "plant": {k: float(v) for k, v in plant.items()},
                   "controller": {k: float(v) for k, v in controller.items()}})
