"""The plant's integrators, chosen by ``PlantSettings.method``.

An integrator integrates the dynamic states over one hold. It is a class built per hold,
``cls(rhs, jac, t0, y0, t1, settings, compiled, workspace)``:

* ``rhs(t, y)`` and ``jac(t, y)``: the right-hand side of the dynamic states and its dense
  Jacobian, Python callables;
* ``settings``: the :class:`ccdmpc.integrate.plant.PlantSettings`;
* ``compiled``: the same right-hand side as a
  :class:`~ccdmpc.model.compiled_rhs.CompiledRHS` (None when the model's is not compiled):
  callable from Python (``compiled(t, y)``), and its kernel from compiled code
  (:func:`ccdmpc.model.compiled_rhs.evaluate_compiled`);
* ``workspace``: a dict the integrator may keep things in from hold to hold (one plant's,
  used by one thread at a time).

It has

* ``run(sample_times) -> (ok, message, step_times, step_states, samples)``: the accepted
  steps in ``(t0, t1]`` (the last one at ``t1``) with their states, and the states at
  ``sample_times`` (None when there are none);
* ``nfev`` and ``njev``: right-hand-side and Jacobian evaluations so far.

An exception from ``rhs`` (e.g. an algebraic solve that fails) may escape ``run``: the
plant reports it as a failed hold. Built in: ``"bdf"``, scipy's BDF with its
steps compiled (:class:`ccdmpc.integrate.bdf.BDFIntegrator`: scipy's start of a hold and
its steps in ccdmpc's fork, :mod:`ccdmpc.integrate.scipy_bdf_fork`; the default).

Adding an integrator: write its class in its own module and add one line to
:data:`INTEGRATORS` (or call :func:`register_integrator` from outside the package).
"""

from __future__ import annotations

from importlib import import_module

#: name -> the integrator class or its "module:attribute"
INTEGRATORS: dict[str, str | type] = {
    "bdf": "ccdmpc.integrate.bdf:BDFIntegrator",
}


def register_integrator(name: str, cls: str | type) -> None:
    """Register ``cls`` as integrator ``name`` (replacing one of that name)."""
    INTEGRATORS[name] = cls


def check_integrator(name: str) -> None:
    """Raise a one-line ValueError unless ``name`` is a registered integrator."""
    if name not in INTEGRATORS:
        raise ValueError(f"method must be one of {tuple(INTEGRATORS)}, got {name!r}")


def integrator_class(name: str) -> type:
    """The integrator class registered as ``name``."""
    check_integrator(name)
    cls = INTEGRATORS[name]
    if isinstance(cls, str):
        module, attribute = cls.split(":")
        cls = getattr(import_module(module), attribute)
    return cls
