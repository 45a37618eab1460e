"""The plant and its integrators: a model integrated over held inputs.

* :mod:`~ccdmpc.integrate.plant` - :class:`Plant` (one hold at a time), its
  :class:`PlantSettings` and each hold's :class:`HoldResult`;
* :mod:`~ccdmpc.integrate.integrators` - the registry ``PlantSettings.method`` names, and
  the interface an integrator implements;
* :mod:`~ccdmpc.integrate.bdf` - the default integrator, scipy's BDF with its steps
  compiled: the driver (:mod:`~ccdmpc.integrate.bdf_steps`), its callbacks
  (:mod:`~ccdmpc.integrate.bdf_callbacks`), the Newton matrix's factorizations
  (:mod:`~ccdmpc.integrate.lu_plans`) and ccdmpc's fork of scipy's BDF, under scipy's BSD
  licence (:mod:`ccdmpc.integrate.scipy_bdf_fork`).

The model's right-hand side, Python and compiled, is :mod:`ccdmpc.model`'s; this package
integrates it.
"""

from ccdmpc.integrate.integrators import register_integrator
from ccdmpc.integrate.plant import HoldResult, Plant, PlantSettings, PlantState

__all__ = ["HoldResult", "Plant", "PlantSettings", "PlantState", "register_integrator"]
