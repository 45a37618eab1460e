"""What the Pareto fronts add (``results/studies.md``): a front against the GA studies.

Hand-made studies over two objectives (J_st, J_size); every expected count below is
worked out from the values in the comments.
"""

from ccdmpc.results.front_report import dominates, front_lines


def row(key, j_st, j_size, generation=1):
    return {"key": key, "status": "ok", "generation": generation,
            "metrics": {"J_st": j_st, "J_size": j_size, "J_tot_m1": j_st + j_size}}


class Study:
    def __init__(self, name, rows, objectives=("J_st", "J_size"), settings="h"):
        self.name, self.rows, self.objectives = name, rows, list(objectives)
        self.members = rows
        self.record = {"status": "finished", "settings_hash": settings, "model_version": "v",
                       "code_version": "12"}
        self.weights = {"J_st": 0.5, "J_sc": 0.5, "J_en": 0.5, "J_size": 0.5}

    exists = True

    def unique_ok(self):
        return self.rows


def test_dominance_is_strict_in_one_objective_and_weak_in_all():
    assert dominates(row("a", 1, 1), row("b", 1, 2), ["J_st", "J_size"])
    assert not dominates(row("a", 1, 1), row("b", 1, 1), ["J_st", "J_size"])
    assert not dominates(row("a", 1, 3), row("b", 2, 2), ["J_st", "J_size"])


def test_the_front_is_counted_against_the_ga_designs():
    # front of the NSGA-II study: (1, 5), (2, 3), (4, 1); (3, 4) is dominated by (2, 3)
    front = Study("pareto_2obj", [row("f1", 1, 5), row("f2", 2, 3), row("f3", 4, 1),
                                  row("x", 3, 4)])
    # the GA design g1 (1.5, 2) dominates f2 only; g2 (0.5, 0.5) dominates all three front
    # members; g3 of another evaluation is left out (it would dominate everything)
    plant = Study("plant_only", [row("g1", 1.5, 2.0)], objectives=("J_tot_m4",))
    simultaneous = Study("simultaneous", [row("g2", 5.0, 6.0)], objectives=("J_tot_m4",))
    other = Study("sequential", [row("g3", 0.1, 0.1)], objectives=("J_tot_m4",),
                  settings="other")
    studies = {"plant_only": plant, "sequential": other, "simultaneous": simultaneous,
               "pareto_2obj": front}
    designs = {"plant_only": plant.rows[0], "sequential": other.rows[0],
               "simultaneous": simultaneous.rows[0]}
    lines = front_lines(studies, designs, {})
    text = "\n".join(lines)
    assert "3 non-dominated of 4 successful designs" in text
    assert "J_st [1, 4], J_size [1, 5]" in text
    # g1 dominates f2 (1.5 <= 2, 2 <= 3); g2 (5, 6) dominates none; g3 is not compared
    assert "1 of its 3 front members are dominated by one of the 2 designs" in text
    assert "Optimized plant (J_st 1.5, J_size 2): no front member dominates it" in text
    # f1 (1, 5) and f2 (2, 3) and f3 (4, 1) against g2 (5, 6): all three dominate it
    assert "Simultaneous CCD-MPC (J_st 5, J_size 6): dominated by 3 front members." in text
    assert "Sequential CCD-MPC" not in text
    # pooled: f1 (1, 5), g1 (1.5, 2) and f3 (4, 1) (g1 dominates f2, f2 dominates x);
    # Eq. (4), m = 4, w = 0.5: f1 313, g1 0.5 (1.5^4 + 2^4) = 10.53, f3 128.5
    assert ("the front has 3 members (2 from `pareto_2obj`, 1 from `plant_only`, 0 from "
            "`simultaneous`); its compromise pick comes from `plant_only`, with Eq. (4) at "
            "10.5.") in text
    assert "a design is not in the store" in text  # no reruns passed: no order stated


def test_no_front_in_the_store_says_so():
    lines = front_lines({"pareto": Study("pareto", [])}, {}, {})
    assert lines == ["No NSGA-II study with a successful evaluation in the store yet."]


def test_the_lowest_value_of_each_objective_is_followed_over_the_generations():
    # generations 1-4; J_st lowest 3, 2, 2, 1 by generation 1, 2, 3, 4; J_size 9, 9, 4, 4
    rows = [row("a", 3, 9, 1), row("b", 2, 10, 2), row("c", 5, 4, 3), row("d", 1, 20, 4)]
    text = "\n".join(front_lines({"pareto": Study("pareto", rows)}, {}, {}))
    assert ("Lowest value evaluated by generation 1, 2, 3, 4: J_st 3, 2, 2, 1; "
            "J_size 9, 9, 4, 4.") in text
