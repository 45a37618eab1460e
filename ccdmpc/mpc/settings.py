"""Typed, validated MPC settings (the controller design variables phi live here)."""

from __future__ import annotations

from dataclasses import dataclass

from ccdmpc.mpc.backends import ALL_DISCRETIZATIONS, DEFAULT_QP_PATH, check_qp_path

BAND_MODES = ("additive", "multiplicative", "relative")
REDUCTIONS = ("auto", "eigen", "time_scale", "none")
DISCRETIZATIONS = ALL_DISCRETIZATIONS


@dataclass(frozen=True)
class MPCSettings:
    """Settings of the centralized MPC (Eqs. 10-12).

    Attributes
    ----------
    dt_s : float
        Controller time step ``phi_1 = Delta t``, s.
    epsilon : float
        Input band ``phi_2`` (0..1).
    tracking_weight : float
        ``phi_3``, the velocity-tracking weight in ``Lambda_x,c`` (per (rad/s)^2).
    horizon : int
        ``N_p`` (paper: 4).
    inputs_applied : int
        Inputs of each plan applied before the next call (paper: 2).
    band : {"additive", "multiplicative"}
        ``"multiplicative"`` is the paper's literal ``(1 -+ eps) u_k|k``, which freezes an
        input that is 0 forever; ``"additive"`` uses
        ``u_k|k -+ eps (u_max - u_min)``; ``"relative"`` (default) is the paper's band with
        a floor,
        ``u_k|k -+ eps max(|u_k|k|, band_floor (u_max - u_min))``, so that an input at 0
        can move while large relative moves (which the linearization cannot follow) are not
        allowed.
    band_floor : float
        Floor of the ``"relative"`` band as a fraction of each input's range: how fast an
        input near 0 can rise (``eps * band_floor`` of its range a call). The default, 0.25,
        is chosen on the hybrid-electric example's base design over UDDS: 0.1 leaves the
        vehicle behind after each dip of the inverter duty (J_st 36 times larger), 0.5 and
        more outrun the linearization (that problem's ASSUMPTIONS.md, section 14).
    input_change_weight : float
        Penalty on squared input changes, each normalized by its range (makes the optimum
        unique; the paper has none: 0 reproduces it literally). The default, 1e4, makes a
        move of 1 % of an input's range cost like a 0.1 rad/s speed error at phi_3 = 100.
        At 1e-2 the penalty is negligible, and the MPC moves a power-split hybrid's
        rectifier duty on differences of rounding; at 1000 it still moves that duty from
        one edge of its band to the other call after call, so that the engine-generator
        pair swings by 100 rad/s and tolerance reruns of the closed loop move J_st by up to
        18 % (docs/decisions.md, "Cost").
    input_effort_weight : float
        Scale of the problem's input-effort penalty (``ControlSpec.input_effort``, e.g. on
        brake and throttle): breaks the tie between, e.g., driving the motor and braking at
        the same time, which the paper's cost (speed tracking and soft bounds only) leaves
        open. 0 reproduces the paper.
    energy_price_scale : float
        Scale of the problem's energy prices (``ControlSpec.energy_prices``) in the cost:
        1 (default) uses them as declared, 0 reproduces the paper's Eq. (12).
    shaping_reference_weight : float
        The tracking weight phi_3 at which the terms Eq. (12) lacks (the input-change
        penalty, the input effort, the problem's regulated states and its energy prices)
        carry their stated weights; at a larger phi_3 they are scaled by
        ``phi_3 / shaping_reference_weight``, so that they break the same ties and price
        energy alike at every phi_3, and phi_3 trades tracking against what it trades it
        against in Eq. (12): the soft state bounds. Below it they keep their
        stated weights (smaller tie-breakers make the closed loop rough: a tolerance rerun
        of a phi_3 = 25 design moves J_st by 33 % with them scaled down, by 0.7 % without,
        results/robustness.md).
        0 keeps them fixed whatever phi_3 (then, at large phi_3, they stop breaking ties:
        tracking gets worse as phi_3 grows, docs/decisions.md, "Every added term means the
        same at every phi_3").
    solver : str
        cvxpy solver name (default ``"CLARABEL"``).
    reduction : {"auto", "eigen", "none"}
        Model reduction: ``"eigen"`` zeroes, one at a time, the capacitance that dominates
        the worst unstable mode of the forward-Euler prediction model until it is stable;
        ``"auto"`` (default) is ``"eigen"`` for forward Euler and ``"none"`` for backward
        Euler, which is stable for every mode and needs none, and ``"time_scale"`` for the
        exact hold: the states of modes faster than ``fastest_mode_s`` made quasi-steady
        (:func:`ccdmpc.mpc.reduction.choose_time_scale_reduction`).
    fastest_mode_s : float
        Time constant, s, below which ``"time_scale"`` makes modes quasi-steady.
    discretization : {"forward_euler", "backward_euler"}
        ``"forward_euler"`` is Eq. (10)'s ``x+ = x + dt C^-1 (A x + B u + ...)``;
        ``"backward_euler"`` evaluates the right-hand side at ``x+``. Forward Euler is
        stable for a mode of frequency w and damping z only if dt < 2 z / w (0.075 s for
        an engine-generator mode of period 2.35 s, damping 0.1), so it forces the
        reduction to remove that mode;
        backward Euler keeps every state dynamic at any dt. ``"exact_hold"`` is the exact
        zero-order-hold step of the linearized model (:mod:`ccdmpc.mpc.exact_hold`): every
        mode kept, undamped by the discretization.
    backend : str
        The QP path: how the QP is transcribed and solved (:mod:`ccdmpc.mpc.backends`; the
        key is named ``backend``, unrelated to a study's executor backend):
        ``"condensed"``, ``"sparse"`` or a registered one; ``"auto"`` (default) is
        ``"condensed"`` for the exact hold and ``"sparse"`` for forward and backward Euler.
    """

    dt_s: float = 1.0
    epsilon: float = 0.25
    tracking_weight: float = 100.0
    horizon: int = 4
    inputs_applied: int = 2
    band: str = "relative"
    band_floor: float = 0.25
    input_change_weight: float = 10000.0
    input_effort_weight: float = 1e-2
    energy_price_scale: float = 1.0
    shaping_reference_weight: float = 100.0
    solver: str = "CLARABEL"
    reduction: str = "auto"
    fastest_mode_s: float = 0.05
    discretization: str = "exact_hold"
    backend: str = "auto"

    @property
    def shaping_scale(self) -> float:
        """Factor on every shaping term: ``max(1, phi_3 / shaping_reference_weight)`` (1
        when the reference is 0)."""
        if self.shaping_reference_weight > 0:
            return max(1.0, self.tracking_weight / self.shaping_reference_weight)
        return 1.0

    @property
    def change_weight(self) -> float:
        """The input-change penalty as it enters the cost (scaled, see ``shaping_scale``)."""
        return self.input_change_weight * self.shaping_scale

    @property
    def effort_weight(self) -> float:
        """The input-effort scale as it enters the cost (scaled, see ``shaping_scale``)."""
        return self.input_effort_weight * self.shaping_scale

    @property
    def price_weight(self) -> float:
        """The energy prices' scale as it enters the cost (``energy_price_scale``, scaled
        like the shaping terms, see ``shaping_scale``)."""
        return self.energy_price_scale * self.shaping_scale

    @property
    def qp_path(self) -> str:
        """``backend`` with ``"auto"`` resolved for the discretization."""
        if self.backend != "auto":
            return self.backend
        return DEFAULT_QP_PATH[self.discretization]

    @property
    def reduction_method(self) -> str:
        """``reduction`` with ``"auto"`` resolved for the discretization."""
        if self.reduction != "auto":
            return self.reduction
        return {"forward_euler": "eigen", "backward_euler": "none",
                "exact_hold": "time_scale"}[self.discretization]

    def __post_init__(self) -> None:
        if not self.fastest_mode_s > 0:
            raise ValueError(f"fastest_mode_s must be > 0, got {self.fastest_mode_s}")
        if not self.dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {self.dt_s}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not self.tracking_weight >= 0:
            raise ValueError(f"tracking_weight must be >= 0, got {self.tracking_weight}")
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ValueError(f"horizon must be an integer >= 1, got {self.horizon!r}")
        if not (isinstance(self.inputs_applied, int) and 1 <= self.inputs_applied
                <= self.horizon):
            raise ValueError(f"inputs_applied must be an integer in [1, horizon], got "
                             f"{self.inputs_applied!r}")
        if self.band not in BAND_MODES:
            raise ValueError(f"band must be one of {BAND_MODES}, got {self.band!r}")
        if self.discretization not in DISCRETIZATIONS:
            raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got "
                             f"{self.discretization!r}")
        if self.reduction not in REDUCTIONS:
            raise ValueError(f"reduction must be one of {REDUCTIONS}, got {self.reduction!r}")
        check_qp_path(self.qp_path, self.discretization)
        if not 0.0 < self.band_floor <= 1.0:
            raise ValueError(f"band_floor must be in (0, 1], got {self.band_floor}")
        if not self.input_change_weight >= 0:
            raise ValueError("input_change_weight must be >= 0")
        if not self.energy_price_scale >= 0:
            raise ValueError("energy_price_scale must be >= 0")
        if not self.input_effort_weight >= 0:
            raise ValueError("input_effort_weight must be >= 0")
        if not self.shaping_reference_weight >= 0:
            raise ValueError("shaping_reference_weight must be >= 0")
        import cvxpy as cp

        if self.solver not in cp.installed_solvers():
            raise ValueError(f"solver {self.solver!r} is not installed; installed: "
                             f"{cp.installed_solvers()}")
