"""A closed loop's start: the consistent initial state, the plant, the prediction model's
reduction and the controller (the backend ``MPCSettings.backend`` names)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ccdmpc.integrate.plant import Plant, PlantSettings
from ccdmpc.linearization.linearize import LinearModel, linearize
from ccdmpc.model.graph_model import GraphModel
from ccdmpc.mpc.backends import Controller, make_controller
from ccdmpc.mpc.reduction import choose_model_reduction, choose_time_scale_reduction
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.spec import ControlSpec


@dataclass(frozen=True)
class LoopSetup:
    """The pieces a run starts from.

    Attributes
    ----------
    x : ndarray
        Initial full state, consistent in the plant model.
    plant : Plant
    mpc : Controller
    """

    x: np.ndarray
    plant: Plant
    mpc: Controller


def prediction_algebraic(model: GraphModel, spec: ControlSpec, settings: MPCSettings,
                         lin: LinearModel, dynamic_in_plant: set[int]) -> np.ndarray:
    """The prediction model's algebraic states: the plant's and those the reduction
    ``settings.reduction_method`` adds; the tracked, bounded and ``prediction_dynamic``
    states that are dynamic in the plant stay dynamic."""
    names = list(model.state_names)
    wanted = [names.index(spec.tracked.state)] + [names.index(b.state) for b in spec.bounds] \
        + [names.index(s) for s in spec.prediction_dynamic]
    keep = tuple(int(i) for i in wanted if int(i) in dynamic_in_plant)
    if settings.reduction_method == "eigen":
        return choose_model_reduction(lin, settings.dt_s, model.algebraic, keep_dynamic=keep)
    if settings.reduction_method == "time_scale":
        ties = tuple(names.index(t.state) for t in spec.ties)
        return choose_time_scale_reduction(lin, settings.fastest_mode_s, model.algebraic,
                                           keep + ties)
    return model.algebraic.copy()


def set_up(model: GraphModel, spec: ControlSpec, mpc_settings: MPCSettings,
           plant_settings: PlantSettings | None, u: np.ndarray, timings: dict) -> LoopSetup:
    """The consistent initial state, the (reduced) plant and the controller at ``t = 0``;
    adds the parts' wall times to ``timings``.

    The run's algebraic warm start begins with the initial state's solve and goes on in the
    plant (unless the plant's model is a reduced one, which starts afresh)."""
    warm = model.warm_start()
    x = model.consistent(model.initial_state, u, model.sink_values(0.0), warm=warm)
    t_red = time.perf_counter()
    plant = Plant.at_operating_point(model, plant_settings, x, u, model.sink_values(0.0),
                                     warm=warm)
    x = plant.consistent(x, u, model.sink_values(0.0))
    timings["plant_reduction_s"] = time.perf_counter() - t_red
    t_lin = time.perf_counter()
    lin = linearize(model, x, u, model.sink_values(0.0))
    timings["linearize_s"] += time.perf_counter() - t_lin
    t_red = time.perf_counter()
    dynamic = {int(i) for i in plant.model.dynamic_index}
    pred_alg = prediction_algebraic(model, spec, mpc_settings, lin, dynamic)
    timings["reduction_s"] += time.perf_counter() - t_red
    return LoopSetup(x, plant, make_controller(model, spec, mpc_settings, pred_alg))
