"""ccdmpc: control co-design with model predictive control for graph-based power systems.

The package follows the flow of a study, and its imports run one way, down this chain::

    graph (declare) -> model (numeric DAE) -> linearization -> mpc -> closedloop
        -> study (manifests, evaluations, store) -> results (reports) -> cli

with ``objectives``, ``design`` (the pymoo problem), ``problem`` (the typed problem
contract and its registry) and ``dependencies`` (the tested versions of scipy and cvxpy,
and the checks of the private parts ccdmpc uses) as leaves below the closed loop
(``tests/test_layers.py``).
"""

__version__ = "0.1.0"
