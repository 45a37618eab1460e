"""Shared test helpers."""

import numpy as np
import pytest

from ccdmpc.problem import problems_package

problems_package()  # the repository's problems/ folder imports as ccdmpc_problems


@pytest.fixture
def rng():
    """A seeded generator: every test that draws random numbers is repeatable."""
    return np.random.default_rng(20261214)


def central_difference(fun, x, step=1e-6):
    """Central finite-difference Jacobian of ``fun`` at ``x`` (relative steps)."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(fun(x))
    jac = np.zeros((f0.size, x.size))
    for k in range(x.size):
        h = step * max(1.0, abs(x[k]))
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        jac[:, k] = (np.asarray(fun(xp)) - np.asarray(fun(xm))) / (2 * h)
    return jac


def hev_start(seed=None):
    """``(model, u, xs, x)``: the HEV (25 degC) at its initial inputs - perturbed within
    5 % of their ranges when ``seed`` is given - and its consistent initial state."""
    from ccdmpc.model import build_model
    from ccdmpc_problems.hev.spec import control_spec
    from ccdmpc_problems.hev.system import build_system

    model = build_model(build_system(25.0))
    u = model.input_nominal.copy()
    for name, value in control_spec().initial_inputs.items():
        u[model.input_names.index(name)] = value
    if seed is not None:
        rng = np.random.default_rng(seed)
        u = np.clip(u + 0.05 * (model.input_upper - model.input_lower) * rng.random(u.size),
                    model.input_lower, model.input_upper)
    xs = model.sink_values(0.0)
    return model, u, xs, model.consistent(model.initial_state, u, xs)


#: An objective module of a user's: the input effort ``1e-3 * sum_holds dt_k ||u_k||^2``.
EFFORT_MODULE = '''"""A user's objectives, outside ccdmpc."""
from ccdmpc.objectives import Objective

EFFORT_SCALE = 1e-3


def input_effort(run):
    dt = run.times_s[1:] - run.times_s[:-1]
    return EFFORT_SCALE * float((dt[:, None] * run.inputs ** 2).sum())


OBJECTIVES = [Objective("J_effort", "Input effort", "1", input_effort, default_weight=0.25)]
'''


@pytest.fixture
def objective_module(tmp_path, monkeypatch):
    """``objective_module(source=EFFORT_MODULE) -> name``: a module of that source in a
    folder of its own on ``sys.path`` (a new name each call: imports are cached)."""
    folder = tmp_path / "user_modules"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    count = []

    def make(source: str = EFFORT_MODULE) -> str:
        count.append(1)
        name = f"user_objectives_{folder.parent.name.replace('-', '_')}_{len(count)}"
        (folder / f"{name}.py").write_text(source)
        return name

    return make
