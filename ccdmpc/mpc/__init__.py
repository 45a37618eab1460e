"""The MPC of Eqs. (10)-(12): one formulation, its transcriptions and their solve paths."""

from ccdmpc.model.energy import EnergyAccounting
from ccdmpc.mpc.backends import make_controller, register_qp_path
from ccdmpc.mpc.exact_hold import ExactHoldMPC
from ccdmpc.mpc.formulation import Formulation
from ccdmpc.mpc.plan import MPCPlan
from ccdmpc.mpc.reduction import choose_model_reduction
from ccdmpc.mpc.settings import MPCSettings
from ccdmpc.mpc.sparse_qp import CentralizedMPC
from ccdmpc.mpc.spec import (
    ControlSpec,
    InputTie,
    PhysicalRange,
    RegulatedState,
    StateBound,
    TrackedState,
)

__all__ = [
    "CentralizedMPC",
    "ControlSpec",
    "EnergyAccounting",
    "ExactHoldMPC",
    "Formulation",
    "InputTie",
    "MPCPlan",
    "MPCSettings",
    "PhysicalRange",
    "RegulatedState",
    "StateBound",
    "TrackedState",
    "choose_model_reduction",
    "make_controller",
    "register_qp_path",
]
