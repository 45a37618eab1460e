"""Time every MPC call of one closed loop of the HEV base design (a benchmark probe).

``python benchmarks/mpc_probe.py UNTIL_S [--cpu] [--save PATH]`` runs under whatever
checkout its ``PYTHONPATH`` names (this one or another, e.g. an older commit's) and
prints JSON: per call the time of the linearization, of the MPC call, the controller's own
parameter update (``plan.setup_s``) and Clarabel's solve time (``plan.solve_s``), Clarabel's
iterations and, where the controller reports them (``last_timing``), its parts; and the
loop's metrics. ``--cpu`` makes every timer this thread's CPU time (robust on a shared
machine; Clarabel's time is then measured around cvxpy's call into it for controllers that
do not time it themselves). ``--save`` writes the calls' inputs (state, last input, sinks,
reference, phi_3) and the prediction model's algebraic set to an ``.npz``, for replays.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def _problem():
    try:  # this repository's layout: problems/ imports as ccdmpc_problems
        from ccdmpc.problem import problems_package

        problems_package()
        from ccdmpc.study.evaluate import problem_model
        from ccdmpc_problems.hev import BASE_DESIGN
    except ImportError:  # older commits: a top-level ``problems`` package
        from ccdmpc.study.evaluate import build_model as problem_model
        from problems.hev import BASE_DESIGN
    return problem_model("hev", BASE_DESIGN)


def _controller_classes():
    try:  # the sparse Eq. (11) controller's module, by its name in this checkout or older
        import ccdmpc.mpc.sparse_qp as sparse_qp
    except ImportError:
        import ccdmpc.mpc.problem as sparse_qp

    classes = [sparse_qp.CentralizedMPC]
    try:
        from ccdmpc.mpc.exact_hold import ExactHoldMPC

        classes.append(ExactHoldMPC)
    except ImportError:
        pass
    return classes


def _iterations(mpc) -> int:
    timing = getattr(mpc, "last_timing", None)
    if timing and "iterations" in timing:
        return int(timing["iterations"])
    stats = getattr(getattr(mpc, "problem", None), "solver_stats", None)
    return int(stats.num_iters) if stats is not None and stats.num_iters is not None else -1


def _cpu_clock() -> dict:
    """Make every ``time.perf_counter`` timer a CPU-time one (this thread's, unaffected by
    other processes), and time cvxpy's Clarabel call by it (``record["clarabel"]``)."""
    time.perf_counter = time.thread_time
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    record = {"clarabel": float("nan")}
    real = CLARABEL.solve_via_data

    def timed(self, *args, **kwargs):
        t0 = time.thread_time()
        out = real(self, *args, **kwargs)
        record["clarabel"] = time.thread_time() - t0
        return out

    CLARABEL.solve_via_data = timed
    return record


def probe(until_s: float, save: str | None = None, cpu: bool = False) -> dict:
    """Run the loop with every MPC call and linearization timed (module docstring)."""
    record = _cpu_clock() if cpu else {}
    import ccdmpc.closedloop.loop as loop
    from ccdmpc.closedloop import ClosedLoopSettings, DriveCycle
    from ccdmpc.mpc import MPCSettings

    calls, saved, lin_times, algebraic = [], [], [], {}
    real_linearize = loop.linearize

    def timed_linearize(*args, **kwargs):
        t0 = time.perf_counter()
        out = real_linearize(*args, **kwargs)
        lin_times.append(time.perf_counter() - t0)
        return out

    loop.linearize = timed_linearize
    for cls in _controller_classes():
        real = cls.__dict__["solve"]

        # (lin, x, u, reference, sinks), plus phi_3 in checkouts whose solve takes it
        def timed(self, lin, x, u, reference, sinks, *weight, _real=real):
            t0 = time.perf_counter()
            plan = _real(self, lin, x, u, reference, sinks, *weight)
            wall = time.perf_counter() - t0
            solve_s = plan.solve_s if not cpu or hasattr(self, "last_timing") \
                else record["clarabel"]
            row = {"mpc_s": wall, "setup_s": plan.setup_s, "solve_s": solve_s,
                   "iterations": _iterations(self), "ok": bool(plan.success),
                   "linearize_s": lin_times[-1] if lin_times else float("nan")}
            row.update({f"part_{k}": v for k, v in getattr(self, "last_timing", {}).items()})
            calls.append(row)
            if save:
                algebraic["mask"] = np.asarray(self.prediction_algebraic)
                saved.append((np.asarray(x, float), np.asarray(u, float),
                              np.asarray(lin.xs, float), np.asarray(reference, float),
                              np.asarray(sinks, float), float(self.settings.tracking_weight)))
            return plan

        cls.solve = timed
    model, spec = _problem()
    t0 = time.perf_counter()
    result = loop.run_closed_loop(model, spec, DriveCycle.builtin("udds"),
                                  MPCSettings(dt_s=1.0),
                                  loop_settings=ClosedLoopSettings(until_s=until_s))
    m = result.metrics
    if save and saved:
        x, u, xs, ref, sinks, w = (np.array(v) for v in zip(*saved, strict=True))
        np.savez_compressed(save, x=x, u=u, xs=xs, reference=ref, sinks=sinks, weight=w,
                            prediction_algebraic=algebraic["mask"])
    keys = ("J_st", "J_en", "mean_abs_speed_error_mph", "mpc_calls", "mpc_failures",
            "mpc_retries", "mpc_wall_s", "linearize_s", "mpc_setup_s", "mpc_solve_s")
    return {"status": result.status, "wall_s": time.perf_counter() - t0,
            "metrics": {k: m.get(k) for k in keys}, "calls": calls}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("until_s", type=float)
    parser.add_argument("--save")
    parser.add_argument("--cpu", action="store_true", help="CPU time instead of wall time")
    args = parser.parse_args()
    print(json.dumps(probe(args.until_s, args.save, args.cpu)))
    sys.exit(0)
