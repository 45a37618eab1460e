"""The MPC call part by part, side by side with other checkouts, and the floor of each part.

``bench_mpc_parts`` runs :mod:`mpc_probe` (one closed loop of the base design, every call
timed) under this checkout and under each ``compare`` checkout, alternately, ``repeats``
times; then replays this checkout's captured calls in process for the floors:

* linearization: the compiled residual-and-Jacobian kernel and the edge-flow gradient alone;
* maps: the matrix products of the scaling and squaring alone (as many doublings as the
  call needs), with the algebraic block's LU;
* condensing: the forward substitution's matrix products alone;
* parameter update: cvxpy's parameter-to-data products and Clarabel's ``update`` alone;
* Clarabel: the smallest iteration count times the median time of one iteration (a solve
  of the call's data again, best of ``passes``);
* retrieval: the plan's state recursion alone.

Medians over calls (all repeats pooled); each replayed time is the best of ``passes``.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("linearization", "maps", "condense", "update", "solve", "retrieve")
LABELS = {"linearization": "linearization (+ energy-price gradient)",
          "maps": "hold maps (elimination, exact step and mean)",
          "condense": "condensing", "update": "parameter update (values, cvxpy map, Clarabel "
          "update)", "solve": "Clarabel's own solve", "retrieve": "retrieval and the rest"}


def run_probe(checkout: Path, until_s: float, save: str | None = None,
              cpu: bool = False) -> dict:
    """:mod:`mpc_probe` under ``checkout`` (its ``PYTHONPATH``), single-threaded BLAS."""
    env = {**os.environ, "PYTHONPATH": str(checkout), "OPENBLAS_NUM_THREADS": "1",
           "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, str(ROOT / "benchmarks" / "mpc_probe.py"), str(until_s)]
    if save:
        cmd += ["--save", save]
    if cpu:
        cmd.append("--cpu")
    out = subprocess.run(cmd, env=env, cwd=checkout, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def summarize(runs: list[dict]) -> dict:
    """Per-call medians of a checkout's probes (``part_*`` where the controller has them)."""
    calls = [c for r in runs for c in r["calls"][1:]]  # the first call builds the solver
    med = statistics.median
    out = {"calls": len(calls), "call_ms": 1e3 * med(c["mpc_s"] + c["linearize_s"]
                                                      for c in calls),
           "mpc_ms": 1e3 * med(c["mpc_s"] for c in calls),
           "linearization_ms": 1e3 * med(c["linearize_s"] for c in calls),
           "setup_ms": 1e3 * med(c["setup_s"] for c in calls),
           "solve_ms": 1e3 * med(c["solve_s"] for c in calls),
           "iterations": med(c["iterations"] for c in calls),
           "iterations_range": [min(c["iterations"] for c in calls),
                                max(c["iterations"] for c in calls)],
           "metrics": runs[0]["metrics"]}
    out["rest_ms"] = 1e3 * med(c["mpc_s"] - c["setup_s"] - c["solve_s"] for c in calls)
    if "part_maps" in calls[0]:
        for part in PARTS[1:]:
            out[f"{part}_ms"] = 1e3 * med(c[f"part_{part}"] for c in calls)
        out["linearization_ms"] = 1e3 * med(c["linearize_s"] + c["part_gradient"]
                                            for c in calls)
        out["retrieve_ms"] = 1e3 * med(c["mpc_s"] - sum(c[f"part_{p}"] for p in (
            "gradient", "maps", "condense", "update", "solve")) for c in calls)
        out["retrieve_only_ms"] = 1e3 * med(c["part_retrieve"] for c in calls)
    return out


def _best(fun, passes: int) -> float:
    """The least CPU time of ``passes`` runs of ``fun``."""
    best = float("inf")
    for _ in range(passes):
        t0 = time.thread_time()
        fun()
        best = min(best, time.thread_time() - t0)
    return best


def floors(instances: str, passes: int = 5, limit: int = 200) -> dict:
    """Replay the captured calls for the floor of each part (module docstring)."""
    import scipy.linalg as sla

    from ccdmpc.linearization import linearize
    from ccdmpc.mpc import MPCSettings, make_controller
    from ccdmpc.mpc.hold_maps import SCALED_NORM, eliminate_algebraic, hold_maps
    from ccdmpc.problem import problems_package
    from ccdmpc.study.evaluate import problem_model
    from ccdmpc_problems.hev import BASE_DESIGN

    problems_package()
    data = np.load(instances)
    model, spec = problem_model("hev", BASE_DESIGN)
    weights = set(np.asarray(data["weight"], float).tolist())
    if len(weights) != 1:
        raise ValueError("the instances must share one tracking weight (phi_3)")
    mpc = make_controller(model, spec, MPCSettings(tracking_weight=weights.pop()),
                          data["prediction_algebraic"])
    rows = {k: [] for k in PARTS}
    per_iteration, iterations = [], []
    n_calls = min(limit, data["x"].shape[0])
    for k in range(n_calls):
        x, u, xs = data["x"][k], data["u"][k], data["xs"][k]
        ref, sinks = data["reference"][k], data["sinks"][k]
        lin = linearize(model, x, u, xs)
        mpc.solve(lin, x, u, ref, sinks)  # leaves its data in the persistent solver
        iterations.append(mpc.last_timing["iterations"])
        per_iteration.append(_best(mpc.clarabel.solver.solve, passes) / max(1, iterations[-1]))
        prices = mpc.formulation.prices_now(x)
        rows["linearization"].append(_best(lambda x=x, u=u, xs=xs, prices=prices: (
            model.residual_and_jacobian_values(x, u, xs),
            model.edge_flow_gradient(x, u, xs, prices)), passes))
        r = lin.V @ sinks[0] + lin.W
        A, B = lin.A.toarray(), lin.B.toarray()
        F, H, _ = eliminate_algebraic(A, B, lin.C, r, mpc.formulation.dyn, mpc.formulation.alg)
        s = max(0, int(np.ceil(np.log2(np.abs(F).sum(axis=0).max() / SCALED_NORM))))
        E, W = np.eye(F.shape[0]), np.zeros((F.shape[0], 2 * H.shape[1]))
        Aaa = A[np.ix_(mpc.formulation.alg, mpc.formulation.alg)]
        rhs = np.zeros((mpc.formulation.alg.size, F.shape[0] + H.shape[1]))

        def products(s=s, E=E, W=W, Aaa=Aaa, rhs=rhs):
            sla.lu_solve(sla.lu_factor(Aaa, check_finite=False), rhs, check_finite=False)
            for _ in range(s + 9):  # s doublings, about 9 products for the polynomial
                E @ W
                E @ E

        rows["maps"].append(_best(products, passes))
        maps = hold_maps(lin, mpc.formulation.dyn, mpc.formulation.alg, mpc.settings.dt_s, r)
        nd, m = mpc.formulation.dyn.size, model.n_inputs
        nv = mpc.formulation.free_inputs.size * mpc.settings.horizon
        phi, gam = maps.step[:, :nd], maps.step[:, nd:nd + m]
        Bv, T = np.zeros((nd, nv)), np.zeros((m, nv))
        rows["condense"].append(_best(lambda phi=phi, gam=gam, Bv=Bv, T=T: [
            phi @ Bv + gam @ T for _ in range(mpc.settings.horizon)], passes))
        values = mpc.parameter_values(maps, lin, x, u, ref)
        path = mpc.clarabel
        a, b, q, _ = path.data(values)
        vec = path.param_vec
        rows["update"].append(_best(lambda path=path, vec=vec, a=a, b=b, q=q: (
            path.a_map @ vec, path.q_map @ vec, path.solver.update(q=q, A=a, b=b)), passes))
        z = np.ones(maps.step.shape[1])
        rows["retrieve"].append(_best(lambda maps=maps, z=z: [
            maps.step @ z for _ in range(mpc.settings.horizon)], passes))
    out = {part: 1e3 * statistics.median(v) for part, v in rows.items() if v}
    out["solve"] = 1e3 * min(iterations) * statistics.median(per_iteration)
    out["per_iteration_ms"] = 1e3 * statistics.median(per_iteration)
    out["replayed_calls"] = n_calls
    return out


def bench_mpc_parts(until_s: float | None, compare: list[str], repeats: int = 1,
                    passes: int = 5, clocks: tuple[str, ...] = ("cpu", "wall")) -> dict:
    """The per-part table's numbers: this checkout and each of ``compare``, alternately, in
    CPU time (the table) and in wall time (the call totals; ``clocks`` may leave it out)."""
    until = 1369.0 if until_s is None else until_s
    names = ["this checkout", *compare]
    paths = {"this checkout": ROOT, **{p: Path(p) for p in compare}}
    clocks = ("cpu", *[c for c in clocks if c != "cpu"])
    runs = {clock: {name: [] for name in names} for clock in clocks}
    with tempfile.TemporaryDirectory() as tmp:
        saved = str(Path(tmp) / "calls.npz")
        for rep in range(repeats):
            for clock in clocks:
                for name in names:
                    save = saved if (rep, clock, name) == (0, "cpu", "this checkout") else None
                    runs[clock][name].append(run_probe(paths[name], until, save,
                                                       cpu=clock == "cpu"))
        floor = floors(saved, passes)
    return {"until_s": until, "repeats": repeats,
            "checkouts": {name: summarize(r) for name, r in runs["cpu"].items()},
            "wall": {name: summarize(r) for name, r in runs.get("wall", {}).items()},
            "floor": floor}


def render_mpc_parts(report: dict) -> list[str]:
    """The Markdown table of :func:`bench_mpc_parts`."""
    cols = report["checkouts"]
    names = list(cols)
    lines = ["## The MPC call, part by part (base design, phi_1 = 1 s)", "",
             f"Every call of a closed loop over the first {report['until_s']:g} s of UDDS, "
             "medians per call of the thread's CPU time (unaffected by other processes on "
             f"this shared machine; {report['repeats']} run(s) of each checkout, "
             "alternately, single-threaded BLAS); the floor from replays of this checkout's "
             "calls (`benchmarks/mpc_parts.py`). Other checkouts time their parameter update "
             "and maps together (setup); their Clarabel time is cvxpy's call into it.", "",
             "| part (ms per call) | " + " | ".join(names) + " | floor |",
             "|---|" + "---|" * (len(names) + 1)]
    floor = report["floor"]
    for part in PARTS:
        cells = []
        for name in names:
            c = cols[name]
            if f"{part}_ms" in c and part != "linearization":
                cells.append(f"{c[f'{part}_ms']:.2f}")
            elif part == "linearization":
                cells.append(f"{c['linearization_ms']:.2f}")
            elif part == "update":
                cells.append(f"{c['setup_ms']:.2f} (setup)")
            elif part == "solve":
                cells.append(f"{c['solve_ms']:.2f}")
            elif part == "retrieve":
                cells.append(f"{c['rest_ms']:.2f} (cvxpy)")
            else:
                cells.append("-")
        lines.append(f"| {LABELS[part]} | " + " | ".join(cells) +
                     f" | {floor.get(part, float('nan')):.2f} |")
    lines.append("| **call: linearization + MPC** | " + " | ".join(
        f"**{cols[n]['call_ms']:.2f}**" for n in names)
        + f" | {sum(floor[p] for p in PARTS):.2f} |")
    lines.append("| Clarabel iterations, median [range] | " + " | ".join(
        f"{cols[n]['iterations']:.0f} [{cols[n]['iterations_range'][0]}-"
        f"{cols[n]['iterations_range'][1]}]" for n in names) +
        f" | {floor['per_iteration_ms']:.3f} ms each |")
    wall = report.get("wall", {})
    if wall:
        lines.append("| call, wall clock | " + " | ".join(
            f"{wall[n]['call_ms']:.2f}" for n in names) + " | |")
    if len(names) > 1:
        base = cols[names[-1]]["call_ms"]
        lines.append(f"| call / {names[-1]}'s (CPU) | " + " | ".join(
            f"{cols[n]['call_ms'] / base:.2f}" for n in names) + " | |")
        if wall:
            lines.append(f"| call / {names[-1]}'s (wall) | " + " | ".join(
                f"{wall[n]['call_ms'] / wall[names[-1]]['call_ms']:.2f}" for n in names)
                + " | |")
    lines += ["", "| closed loop | " + " | ".join(names) + " |",
              "|---|" + "---|" * len(names)]
    for key in ("mpc_calls", "mpc_failures", "mpc_retries", "J_st", "J_en",
                "mean_abs_speed_error_mph"):
        lines.append(f"| {key} | " + " | ".join(
            _fmt(cols[n]["metrics"].get(key)) for n in names) + " |")
    return lines + [""]


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.6g}" if isinstance(v, float) else str(v)
