"""ccdmpc: control co-design with model predictive control for graph-based power systems.

The package follows the flow of a study::

    graph (declare) -> model (numeric DAE) -> linearization -> mpc -> closedloop
        -> objectives -> design (pymoo problem) -> study (manifests, store) -> results
"""

__version__ = "0.1.0"
