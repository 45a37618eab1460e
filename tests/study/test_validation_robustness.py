"""The validation report's robustness rows (ccdmpc.results.validation_report)."""

import pytest

from ccdmpc.results.validation_report import robustness_table


def _run(j_st, j_en, err, j_sc=0.0):
    return {"J_st": j_st, "J_en": j_en, "mean_abs_speed_error_mph": err, "J_sc": j_sc}


def test_every_tolerance_rerun_is_compared_with_its_run_and_summarized():
    runs = {
        "base": _run(2.0, 1.0, 0.5),
        "base_rtol_1e-6": _run(2.02, 1.0, 0.5),        # +1 %: within 3 %
        "base_rtol_3e-6": _run(2.0, 1.05, 0.5),        # J_en +5 %: outside
        "second": _run(4.0, 0.5, 1.0, 0.1),
        "second_rtol_2e-6": _run(3.8, 0.5, 1.01, 0.12),  # J_st -5 %
        "orphan_rtol_1e-6": _run(1.0, 1.0, 1.0),       # no run "orphan": ignored
        "second_epsilon_0.4": _run(9.0, 9.0, 9.0),     # not a rerun
    }
    lines = robustness_table(runs)
    rows = [line for line in lines if line.startswith("| base_rtol") or
            line.startswith("| second_rtol")]
    assert rows == [
        "| base_rtol_1e-6 | base | 1.0 % | 0.0 % | 0.0 % | 0 |",
        "| base_rtol_3e-6 | base | 0.0 % | 5.0 % | 0.0 % | 0 |",
        "| second_rtol_2e-6 | second | 5.0 % | 0.0 % | 1.0 % | 0.02 |",
    ]
    summary = lines[lines.index("| run | reruns | J_st | J_en | mean error | within |") + 2:]
    assert summary == ["| base | 2 | 1.0 % | 5.0 % | 0.0 % | 1 of 2 |",
                       "| second | 1 | 5.0 % | 0.0 % | 1.0 % | 0 of 1 |"]
    assert not any("orphan" in line or "epsilon" in line for line in lines)


@pytest.mark.parametrize("limit, within", [(0.06, "2 of 2"), (0.005, "0 of 2")])
def test_the_limit_decides_what_is_within(limit, within):
    runs = {"base": _run(2.0, 1.0, 0.5), "base_rtol_1e-6": _run(2.02, 1.0, 0.5),
            "base_rtol_3e-6": _run(2.0, 1.05, 0.5)}
    assert robustness_table(runs, limit=limit)[-1].endswith(f"| {within} |")
