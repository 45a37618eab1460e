"""Test oracles of the MPC: the same QP posed independently, to check the production
controllers against.

* :class:`tests.oracles.direct_qp.DirectClarabelMPC` assembles the exact-hold QP for
  Clarabel from the declared problem data alone (its own elimination, ``expm``, band, ties
  and costs; it shares no code with :mod:`ccdmpc.mpc`).
* :class:`tests.oracles.sparse_hold.SparseHoldMPC` writes the exact-hold QP in sparse form
  (states as variables) over the same discretization as the condensed controller, solved by
  cvxpy's ordinary path.

Both follow :class:`ccdmpc.mpc.backends.Controller`. :func:`register_oracles` makes them
selectable by ``MPCSettings.backend`` for the calling test.
"""

from __future__ import annotations

from ccdmpc.mpc.backends import register_qp_path

#: QP path name -> factory, each for the exact hold.
ORACLES = {"direct_clarabel": "tests.oracles.direct_qp:DirectClarabelMPC",
           "sparse_hold": "tests.oracles.sparse_hold:SparseHoldMPC"}


def register_oracles() -> None:
    """Register every oracle under its name in :data:`ORACLES`."""
    for name, factory in ORACLES.items():
        register_qp_path(name, factory, ("exact_hold",))
