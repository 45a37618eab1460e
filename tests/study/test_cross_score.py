"""The cross-evaluation report's score section on designs built by hand (no store): the
cycle weights read from a manifest's text and the robust study's convergence line."""

from ccdmpc.results.cross_report import CrossDesign
from ccdmpc.results.cross_score import convergence_lines, score_section
from ccdmpc.study.cross_evaluation import manifest_cycle_weights, manifest_cycles

ROBUST_TEXT = '[run]\nproblem = "hev"\ncycles = { udds = 2.0, "data/my.csv" = 0.5 }\n'


def robust(best_by_generation, text=ROBUST_TEXT):
    return CrossDesign("robust", "robust", True, {"J_tot_m4": 3.0, "design": {}}, True, {},
                       text, {}, best_by_generation)


def test_cycle_weights_are_read_in_the_manifests_order_with_csv_stems():
    assert list(manifest_cycle_weights(ROBUST_TEXT).items()) == [("udds", 2.0), ("my", 0.5)]
    assert manifest_cycles(ROBUST_TEXT) == ("udds", "my")
    assert manifest_cycle_weights('[run]\ncycle = "udds"\n') == {}
    assert manifest_cycles('[run]\ncycle = "udds"\n') == ("udds",)
    assert manifest_cycle_weights("[run\n") == {} and manifest_cycles("[run\n") == ()


def test_the_convergence_line_states_the_running_lowest_by_fifth_generation():
    # stored best values per generation; generation 6 stored a worse one than 5
    stored = {1: 80.0, 2: 40.0, 3: 20.0, 4: 10.0, 5: 8.0, 6: 9.0, 7: 6.0}
    (line,) = convergence_lines(robust(stored))
    # running lowest: 5 -> 8, 7 -> 6; generation 7 against 6's running lowest 8: -25 %
    assert line == ("- Study `robust`'s lowest J_tot (m = 4) by generation 5, 7: 8, 6; "
                    "generation 7, the last stored, changed it by -25.0 %.")
    assert convergence_lines(robust({1: 5.0})) == []


def test_a_single_cycle_robust_study_is_not_scored():
    design = robust({}, text='[run]\ncycle = "udds"\n')
    lines = score_section({"robust": design})
    assert lines == ["Not computed: study `robust` does not run over several cycles."]


def test_a_robust_design_without_its_runs_is_not_compared_and_says_so():
    plant = CrossDesign("plant_only", "plant_only", True, None, True, {})
    lines = score_section({"plant_only": plant, "robust": robust({})})
    assert "| Robust CCD-MPC | `robust` | " + " | ".join(["not run on every cycle"] * 5) \
        + " |" in lines
    assert lines[-1] == ("- Optimized plant (`plant_only`) against the robust design: not "
                         "compared (Optimized plant's run on one of udds, my is missing or "
                         "failed).")
