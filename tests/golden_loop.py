"""The short HEV closed loops that pin the evaluation numerics (see test_golden_evaluation).

``python tests/golden_loop.py DT_S [UNTIL_S] [--rtol R] [--tracking-scale S]`` prints the
pinned metrics of one loop as JSON (used to measure the tolerance).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "experiments" / "validate_base.toml"
UNTIL_S = 90.0

#: (label, path into the metrics) of every pinned value.
PINNED = (("J_st", ("J_st",)), ("J_sc", ("J_sc",)), ("J_en", ("J_en",)),
          ("mean_abs_speed_error_mph", ("mean_abs_speed_error_mph",)),
          ("supplied_MJ", ("energy_audit", "supplied_MJ")),
          ("brake_MJ", ("energy_audit", "brake_MJ")),
          ("soc_delta_corr", ("prediction_check", "soc_delta_corr")),
          ("mpc_calls", ("mpc_calls",)), ("mpc_failures", ("mpc_failures",)))


def golden_metrics(dt_s: float, until_s: float = UNTIL_S, rtol: float | None = None,
                   tracking_scale: float = 1.0) -> dict:
    """The pinned metrics of the base design at ``dt_s`` over ``until_s`` of UDDS."""
    from ccdmpc.closedloop.loop import run_closed_loop
    from ccdmpc.problem import problems_package
    from ccdmpc.study.evaluate import problem_model
    from ccdmpc.study.simulation_manifest import load_simulation_manifest

    problems_package()
    manifest = load_simulation_manifest(MANIFEST, until_override=until_s)
    controller = dataclasses.replace(
        manifest.controller, dt_s=float(dt_s),
        tracking_weight=manifest.controller.tracking_weight * tracking_scale)
    plant = manifest.plant if rtol is None else dataclasses.replace(manifest.plant, rtol=rtol)
    model, spec = problem_model(manifest.problem, manifest.design)
    result = run_closed_loop(model, spec, manifest.cycle, controller, plant,
                             manifest.objectives, manifest.limits)
    assert result.status == "ok", result.reason
    out = {}
    for label, path in PINNED:
        value = result.metrics
        for part in path:
            value = value[part]
        out[label] = value
    return out


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("dt_s", type=float)
    parser.add_argument("until_s", type=float, nargs="?", default=UNTIL_S)
    parser.add_argument("--rtol", type=float)
    parser.add_argument("--tracking-scale", type=float, default=1.0)
    args = parser.parse_args()
    print(json.dumps(golden_metrics(args.dt_s, args.until_s, args.rtol, args.tracking_scale)))
    sys.exit(0)
