"""The paper's four objectives, Eqs. (5)-(8).

* ``J_st = 1e-7 sum_j ||x_j - r_j||^2_Lambda_x`` over samples ``t_j = j dt_e``;
* ``J_sc = 1e-10 sum_j ||s_j||^2_Lambda_s`` with ``s`` the *violation* of each bound (the
  text's ``max(|x - x_min|, |x - x_max|)`` would be positive inside the bounds too; the
  paper's J_sc = 0 for designs that "do not violate" shows it means the violation);
* ``J_en = 1e-7 sum_edges integral(Lambda_p y dt)`` (trapezoid rule);
* ``J_size = 1e-1 w_c . theta_c``.

``dt_e`` is not stated in the paper. With the tracked wheel speed in rad/s, weight 100 and
the paper's 1.2-1.4 mph mean errors, ``J_st ~ 10`` (Table 3) needs ``dt_e ~ 0.01 s``; that is
the default. J_en's integrand is sampled more coarsely (it is smooth within each input hold,
and every hold boundary is a sample).
"""

from __future__ import annotations

from collections.abc import Mapping

from ccdmpc.objectives.objective import Objective

ST_SCALE, SC_SCALE, EN_SCALE, SIZE_SCALE = 1e-7, 1e-10, 1e-7, 1e-1


def size_objective(design: Mapping[str, float], size_weights: Mapping[str, float]) -> float:
    """``J_size = 0.1 * sum_c w_c theta_c`` (Eq. 8)."""
    return SIZE_SCALE * float(sum(w * design[name] for name, w in size_weights.items()))


TRACKING = Objective(
    "J_st", "State tracking error", "1",
    lambda run: ST_SCALE * run.accumulator.tracking_sum)
CONSTRAINTS = Objective(
    "J_sc", "State constraint violations", "1",
    lambda run: SC_SCALE * run.accumulator.slack_sum)
ENERGY = Objective(
    "J_en", "Energy used", "1",
    lambda run: EN_SCALE * run.accumulator.energy_J)
SIZE = Objective(
    "J_size", "Heat exchanger size", "1",
    lambda run: size_objective(run.design, run.size_weights), design_only=True)
#: The paper's four objectives, in the order of Eq. (4): every run's objectives begin with
#: them (a manifest or problem may declare more, :mod:`ccdmpc.objectives.registry`).
PAPER_OBJECTIVES = (TRACKING, CONSTRAINTS, ENERGY, SIZE)
