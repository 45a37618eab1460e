"""``results/studies.md``: the four questions answered from a hand-made store.

The store is :func:`tests.study.test_rerun_spread.rerun_store`'s (studies plant_only,
sequential and simultaneous, reruns inserted by hand); every expected number below is
worked out from its values in the comments.
"""

import pytest

from ccdmpc.cli import main
from ccdmpc.problem import Reference
from ccdmpc.results.studies_report import CausesError, read_causes
from ccdmpc.results.tables import write_tables
from tests.study.test_rerun_spread import rerun_store  # noqa: F401 (the fixture)

REFERENCE = Reference(designs={"simultaneous": {"J_st": 2.0, "J_tot_m1": 4.2, "mph": 1.0,
                                                "phi": (0.5, 0.2, 1000.0), "generation": None}})


def page(store, tmp_path, causes_text=None):
    causes = None
    if causes_text is not None:
        causes = tmp_path / "causes.toml"
        causes.write_text(causes_text)
    write_tables(store, tmp_path / "r", reference=REFERENCE, causes=causes)
    return (tmp_path / "r" / "studies.md").read_text()


def section(text: str, heading: str) -> str:
    return text.split(f"## {heading}")[1].split("\n## ")[0]


def row(text: str, label: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip("|").split("|")[1:]]


def test_the_ordering_is_stated_against_the_spread(rerun_store, tmp_path):  # noqa: F811
    text = page(rerun_store, tmp_path)
    # J_tot (m = 1): s 4 [4, 5.1], q 5 [5, 5.2]: they overlap; (m = 4): s [10, 14], q [20, 21]
    assert row(text, "Simultaneous CCD-MPC")[:2] == ["4 [4, 5.1]", "4.2"]
    assert ("Simultaneous CCD-MPC < Sequential CCD-MPC in J_tot (m = 1): not resolved"
            in text)
    assert "Simultaneous CCD-MPC < Sequential CCD-MPC in J_tot (m = 4): holds" in text


def test_a_step_of_the_order_that_does_not_hold_cites_the_causes_naming_it(
        rerun_store, tmp_path):  # noqa: F811
    # s against q overlaps in J_tot (m = 1) only; q < p holds in both totals (q [5, 5.2],
    # p [6.9, 7.5]; [20, 21] against [29, 31]); p < i is unknown (i has no reruns)
    text = page(rerun_store, tmp_path, '[[cause]]\norders = ["simultaneous < sequential"]\n'
                'text = "The GA stopped early."\n[[cause]]\n'
                'orders = ["sequential < plant_only"]\ntext = "Not cited."\n')
    order = section(text, "Does the paper's ordering hold?")
    assert ("- Why Simultaneous CCD-MPC < Sequential CCD-MPC does not hold in J_tot (m = 1): "
            "(1).") in order
    assert order.count("- Why ") == 1
    assert "1. The GA stopped early." in section(text, "Differences")
    bare = page(rerun_store, tmp_path)
    assert ("- Why Simultaneous CCD-MPC < Sequential CCD-MPC does not hold in J_tot (m = 1): "
            "not stated yet.") in bare


def test_the_gain_over_the_optimized_plant_pairs_each_tolerance(rerun_store, tmp_path):  # noqa: F811
    text = page(rerun_store, tmp_path)
    gains = section(text, "What co-design gains")
    # sequential against plant_only, J_tot (m = 1): stored 7 -> 5 (28.6 %), at 2e-6
    # 7.5 -> 5.2 (30.7 %); simultaneous: 7 -> 4 (42.9 %), at 2e-6 7.5 -> 5.1 (32.0 %)
    assert row(gains, "Sequential CCD-MPC")[0] == "28.6% reduction [28.6, 30.7]"
    assert row(gains, "Simultaneous CCD-MPC")[0] == "42.9% reduction [32.0, 42.9]"


def test_the_controller_values_and_what_they_buy(rerun_store, tmp_path):  # noqa: F811
    text = section(page(rerun_store, tmp_path), "The controller variables")
    assert row(text, "Simultaneous CCD-MPC")[-1] == "0.5, 0.2, 1e+03"  # the paper's φ
    # the simultaneous study holds one design (s): dt_s = 1, J_tot 4 / 10, J_st 1, J_en 1,
    # J_size 2
    assert row(text, "dt_s") == ["1", "1", "100%", "4", "10", "1", "1", "2"]


def test_each_difference_over_ten_percent_cites_its_cause(rerun_store, tmp_path):  # noqa: F811
    text = page(rerun_store, tmp_path, '[[cause]]\nfigures = ["J_st"]\n'
                'text = "Tracking is tighter here."\n')
    # J_st 1 against 2 (-50 %) is listed; J_tot 4 against 4.2 (-4.8 %) and 1 mph are not
    differences = section(text, "Differences")
    assert "| Simultaneous CCD-MPC | J_st | 1 | 2 | -50% | (1) |" in differences
    assert "J_tot (m = 1) | 4 |" not in differences and "mean error" not in differences
    assert "1. Tracking is tighter here." in differences
    assert "no stated cause" not in differences
    uncovered = section(page(rerun_store, tmp_path), "Differences")
    assert "| -50% | not stated yet |" in uncovered
    assert "1 difference(s) above have no stated cause yet." in uncovered


@pytest.mark.parametrize("text, message", [
    ('[[cause]]\nfigures = ["J_xx"]\ntext = "a"\n', "cause 1: .*unknown figures \\['J_xx'\\]"),
    ('[[cause]]\nfigures = ["J_st"]\n', "cause 1: needs 'figures'"),
    ('[[cause]]\nfigures = ["J_st"]\ndesigns = ["best"]\ntext = "a"\n',
     "cause 1: unknown designs \\['best'\\]"),
    ("[[cause]\n", "causes.toml: "),
    ('[[cause]]\norders = ["plant_only < simultaneous"]\ntext = "a"\n',
     "cause 1: orders \\['plant_only < simultaneous'\\] are not steps"),
])
def test_a_malformed_causes_file_is_one_error_naming_it(tmp_path, text, message):
    path = tmp_path / "causes.toml"
    path.write_text(text)
    with pytest.raises(CausesError, match=message):
        read_causes(path)


def test_the_cli_reports_a_bad_causes_file_in_one_line(rerun_store, tmp_path, capsys):  # noqa: F811
    bad = tmp_path / "causes.toml"
    bad.write_text('[[cause]]\nfigures = ["nope"]\ntext = "a"\n')
    code = main(["tables", "--store", str(rerun_store), "--out", str(tmp_path / "o"),
                 "--causes", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown figures ['nope']" in err
    assert read_causes(tmp_path / "missing.toml") == []


def test_the_minimized_total_is_split_into_its_weighted_terms(rerun_store, tmp_path):  # noqa: F811
    text = section(page(rerun_store, tmp_path), "The controller variables")
    text = text.split("What the minimized J_tot (m = 4) is made of")[1]
    # every study's manifest text is empty: the default weights, 0.5 each. s: J_st 1,
    # J_sc 0, J_en 1, J_size 2 -> 0.5 * (1, 0, 1, 16) = (0.5, 0, 0.5, 8) of 9
    assert row(text, "Simultaneous CCD-MPC")[-4:] == ["5.6%", "0.0%", "5.6%", "88.9%"]
    # p: J_st 3 -> (40.5, 0, 0.5, 8) of 49
    assert row(text, "Optimized plant")[-4:] == ["82.7%", "0.0%", "1.0%", "16.3%"]


def test_term_shares_use_the_study_weights():
    from ccdmpc.results.total_shares import study_weights, term_shares
    record = {"problem": "toys.thermal_loop", "manifest_path": "m.toml",
              "manifest_text": "[objectives]\nw_st = 3.0\nw_en = 1.0\n"}
    weights = study_weights(record)
    assert weights == {"J_st": 3.0, "J_sc": 0.5, "J_en": 1.0, "J_size": 0.5}
    # 3 * 2^4 = 48, 0.5 * 0, 1 * 1, 0.5 * 1 -> of 49.5
    shares = term_shares({"J_st": 2.0, "J_sc": 0.0, "J_en": 1.0, "J_size": 1.0}, weights)
    assert shares == pytest.approx({"J_st": 48 / 49.5, "J_sc": 0.0, "J_en": 1 / 49.5,
                                    "J_size": 0.5 / 49.5})
    assert term_shares({"J_st": float("nan"), "J_sc": 0, "J_en": 1, "J_size": 1},
                       weights) is None
    assert study_weights({**record, "manifest_text": "[objectives]\nw_xx = 1\n"}) is None


def test_table5_differences_cite_the_causes_of_either_design(rerun_store, tmp_path):  # noqa: F811
    from ccdmpc.results.tables import write_tables as tables
    reference = Reference(reductions={"simultaneous": (
        "50.0% reduction", "0.00% reduction", "0.00% reduction", "10.0% reduction",
        "55.0% reduction")})
    causes = tmp_path / "causes.toml"
    causes.write_text('[[cause]]\nfigures = ["J_st"]\ndesigns = ["initial"]\n'
                      'text = "The initial design tracks worse."\n')
    tables(rerun_store, tmp_path / "r", reference=reference, causes=causes)
    text = section((tmp_path / "r" / "studies.md").read_text(), "Differences")
    rows = text.split("Table 5, each design's reduction")[1]
    # initial i against s: J_st 4 -> 1 (75 % against 50 %: listed, the initial's cause);
    # J_sc 0 -> 0 and J_en 1 -> 1 (0 % as printed: not listed); J_size 2 -> 2 (0 % against
    # 10 %: listed, no cause); J_tot (m = 1) 9 -> 4 (55.6 % against 55 %: within 10 %)
    assert "| Simultaneous CCD-MPC | J_st | 75.0% reduction | 50.0% reduction | (1) |" in rows
    assert ("| Simultaneous CCD-MPC | J_size | 0.0% reduction | 10.0% reduction | "
            "not stated yet |") in rows
    assert "J_sc" not in rows and "J_en" not in rows and "J_tot" not in rows
    assert "1 difference(s) above have no stated cause yet." in text


@pytest.mark.parametrize("text, percent", [
    ("18.7% reduction", 18.7), ("3.1% increase", -3.1), ("∞ increase", -float("inf")),
    ("0.00% reduction", 0.0), ("-", None)])
def test_printed_reductions_read_as_signed_percent(text, percent):
    from ccdmpc.results.reduction_differences import printed_percent
    assert printed_percent(text) == percent
