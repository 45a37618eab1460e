"""The closed loop: MPC calls, the nonlinear plant between them, a drive cycle."""

from ccdmpc.closedloop.cycle import CycleError, DriveCycle
from ccdmpc.closedloop.loop import ClosedLoopSettings, run_closed_loop

__all__ = ["ClosedLoopSettings", "CycleError", "DriveCycle", "run_closed_loop"]
