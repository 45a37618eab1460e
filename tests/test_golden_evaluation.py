"""Golden closed loops: guard the declared evaluation version.

Two short closed loops of the HEV base design (``experiments/validate_base.toml``, the
first 90 s of UDDS - it idles for about 20 s) at phi_1 = 1 s and phi_1 = 3 s. Their
non-timing metrics are pinned below together with the :data:`EVALUATION_VERSION` they
belong to. A change of the numerics (model, linearization, MPC, closed loop, objectives,
defaults) fails this test: then bump ``ccdmpc.study.versions.EVALUATION_VERSION`` and re-pin
(``python tests/golden_loop.py 1`` and ``... 3`` print the new values) in one commit, so
stores refuse to mix old and new numbers.

Tolerance (measured on a 2-core machine, numpy/OpenBLAS; see
docs/long-runs.md): two runs in one process, runs in fresh processes and runs with
``OPENBLAS_NUM_THREADS=1`` are bit-identical. A perturbation far above last-bit noise
(plant ``rtol`` or tracking weight times 1 + 1e-9) moves the metrics by at most 4.5e-6
relative (``supplied_MJ`` at phi_1 = 1 s, a small net energy; the others <= 4e-7), at
phi_1 = 3 s by <= 1.4e-8. Real numerics changes move them much more: plant ``rtol`` 1e-5 ->
1e-6 by up to 7.4e-5 at phi_1 = 3 s (J_st 3.7e-5, speed error 2.7e-5, supplied 2.1e-5,
brake 7.4e-5) and by 0.15 (J_st) at phi_1 = 1 s; a tracking weight 10 % off by about
0.25 (brake) / 1.3e-4 (J_st) at 3 s and 0.26 (J_st) at 1 s. The negative test lowers the
weight by 10 %, to phi_3 = 90: above phi_3 = 100 every other cost term scales with it, so a
higher weight changes only the soft bounds' relative price. :data:`RTOL` = 1e-5 sits
between;
counts (``mpc_calls``, ``mpc_failures``) must be equal.
"""

import pytest
from golden_loop import golden_metrics

from ccdmpc.study.versions import EVALUATION_VERSION

#: The evaluation version the pinned values belong to.
PINNED_VERSION = "12"
RTOL = 1e-5
ATOL = 1e-12  # for values that are exactly zero (J_sc)

GOLDEN = {
    1.0: {"J_st": 0.003047362658833421, "J_sc": 0.0, "J_en": 0.044180861706505606,
          "mean_abs_speed_error_mph": 0.07424219423132412, "supplied_MJ": 0.03897553876781717,
          "brake_MJ": 8.655714790610478e-07, "soc_delta_corr": 0.9951461124916461,
          "mpc_calls": 45, "mpc_failures": 0},
    3.0: {"J_st": 0.14421428993693305, "J_sc": 0.0, "J_en": 0.04286930124984528,
          "mean_abs_speed_error_mph": 0.5172736852173825, "supplied_MJ": 0.028410597155165262,
          "brake_MJ": 0.0008140563779803929, "soc_delta_corr": 0.9199744056594135,
          "mpc_calls": 15, "mpc_failures": 0},
}


def mismatches(metrics: dict, golden: dict) -> list[str]:
    """Metrics outside the tolerance of the pinned values (counts must be equal)."""
    out = []
    for name, pinned in golden.items():
        value = metrics[name]
        if isinstance(pinned, int):
            ok = value == pinned
        else:
            ok = value == pytest.approx(pinned, rel=RTOL, abs=ATOL)
        if not ok:
            out.append(f"{name}: {value!r}, pinned {pinned!r}")
    return out


def test_the_pinned_values_belong_to_the_declared_evaluation_version():
    assert PINNED_VERSION == EVALUATION_VERSION, (
        "EVALUATION_VERSION changed: re-pin GOLDEN for it (python tests/golden_loop.py 1, 3) "
        "and set PINNED_VERSION")


@pytest.mark.parametrize("dt_s", [1.0, 3.0])
def test_golden_closed_loop(dt_s):
    problems = mismatches(golden_metrics(dt_s), GOLDEN[dt_s])
    assert not problems, (
        f"the evaluation numerics changed at phi_1 = {dt_s} s: " + "; ".join(problems)
        + ". If intended, bump ccdmpc.study.versions.EVALUATION_VERSION and re-pin GOLDEN "
        "(python tests/golden_loop.py DT) with PINNED_VERSION")


NEGATIVE = [pytest.param(3.0, {"rtol": 1e-6}, id="dt3-plant-rtol-1e-6"),
            pytest.param(3.0, {"tracking_scale": 0.9}, id="dt3-tracking-weight-10%"),
            pytest.param(1.0, {"rtol": 1e-6}, id="dt1-plant-rtol-1e-6",
                         marks=pytest.mark.slow),
            pytest.param(1.0, {"tracking_scale": 0.9}, id="dt1-tracking-weight-10%",
                         marks=pytest.mark.slow)]


@pytest.mark.parametrize(("dt_s", "change"), NEGATIVE)
def test_the_tolerance_catches_a_numerics_change(dt_s, change):
    """Numerics changes (a tighter plant tolerance, a 10 % controller weight) fail it."""
    assert mismatches(golden_metrics(dt_s, **change), GOLDEN[dt_s])
