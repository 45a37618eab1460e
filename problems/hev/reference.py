"""What the paper publishes about this problem: the controller options and the numbers its
tables, figures and validation are compared against (Docimo et al., Secs. V-VI)."""

from __future__ import annotations

from ccdmpc.problem import Reference

#: The controller design variables phi_1..phi_3 (MPCSettings field names) and their options
#: (Sec. V.A).
CONTROLLER_CHOICES: dict[str, tuple[float, ...]] = {
    "dt_s": (0.5, 1.0, 2.0, 3.0),  # phi_1
    "epsilon": (0.2, 0.25, 0.3, 0.35, 0.4),  # phi_2
    "tracking_weight": (10.0, 25.0, 50.0, 100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0,
                        800.0, 900.0, 1000.0, 1500.0, 2000.0, 3000.0, 5000.0, 10000.0,
                        50000.0, 100000.0),  # phi_3
}

#: The paper's Tables 3 and 4: theta_c1..6, phi_1..3, J_st, J_sc, J_en, J_size, J_tot (m=1),
#: mean tracking error (mph, from the text of Sec. VI) and the generation of the best design.
PAPER = {
    "initial": {"theta": (22.5, 7.91, 73.2, 29.7, 16.9, 7.28), "phi": (1, 0.25, 100),
                "J_st": 13.1, "J_sc": 0.0, "J_en": 1.48, "J_size": 15.0, "J_tot_m1": 14.8,
                "mph": 1.41, "generation": 1},
    "plant_only": {"theta": (38.2, 1.56, 0.639, 8.64, 13.7, 4.35), "phi": (1, 0.25, 100),
                   "J_st": 10.7, "J_sc": 0.0, "J_en": 1.25, "J_size": 6.28, "J_tot_m1": 9.10,
                   "mph": 1.27, "generation": 11},
    "sequential": {"theta": (38.2, 1.56, 0.639, 8.64, 13.7, 4.35), "phi": (1, 0.25, 1000),
                   "J_st": 7.69, "J_sc": 0.0, "J_en": 1.24, "J_size": 6.28, "J_tot_m1": 7.60,
                   "mph": None, "generation": 3},
    "simultaneous": {"theta": (20.2, 4.41, 11.6, 17.5, 2.89, 7.76), "phi": (0.5, 0.2, 1000),
                     "J_st": 5.58, "J_sc": 0.0752, "J_en": 1.32, "J_size": 5.66,
                     "J_tot_m1": 6.32, "mph": 0.99, "generation": None},
}
#: The paper's Table 5 (reductions against the initial design), as printed.
PAPER_TABLE5 = {
    "plant_only": ("18.7% reduction", "0.00% reduction", "15.3% reduction", "58.2% reduction",
                   "38.6% reduction"),
    "sequential": ("41.3% reduction", "0.00% reduction", "16.5% reduction", "58.2% reduction",
                   "48.6% reduction"),
    "simultaneous": ("57.4% reduction", "∞ increase", "11.0% reduction", "62.3% reduction",
                     "57.3% reduction"),
}

#: Section V.B, the base design (theta_1..5 = 100, theta_6 = 3, phi = (1 s, 0.25, 100)):
#: mean tracking error 1.20 mph; maximum violations SOC 0.0084, battery temperature 0 degC,
#: planetary gear 0.14 degC; motor, generator and power electronics inside their bounds.
VALIDATION = {
    "mean_abs_speed_error_mph": "1.20",
    "max_violation": {"SOC": "0.0084", "battery surface temperature": "0.0",
                      "planetary gear temperature": "0.14"},
}

VALIDATION_NOTES = (
    "## Reading these figures",
    "",
    "* **The powertrain can no longer cheat** (`problems/hev/ASSUMPTIONS.md`, \"A powertrain "
    "that cannot cheat\"): a one-way clutch stops the engine turning backwards, the engine "
    "gives no fuelled torque at rest (its full-load torque ramps from 0 at rest to the "
    "table at 1200 rpm, so it must be spun up by the generator), the rectifier's gates "
    "open the generator's circuit at duty 0, and a run whose SOC leaves [0, 1] ends as "
    "failed and is not scored.",
    "* **The controller** (README, \"Decisions where the paper is silent\"; the variants "
    "table shows each departure's effect): the prediction is the exact zero-order-hold step "
    "of each call's linearization (Eq. (10)'s forward Euler cannot keep the engine-generator "
    "mode at dt >= 0.075 s), the states are substituted forward (a condensed QP), the input "
    "band is the paper's (1 -+ eps) u with a floor of eps x 10 % of each input's range (the "
    "additive band allowed duty moves of 0.25, across which one linearization of the "
    "bilinear power electronics predicts the battery badly), and the cost prices the energy "
    "J_en measures plus friction braking (ECMS-style, with an SOC-dependent equivalence "
    "factor; problems/hev/spec.py).",
    "* **J_size = 50** is 0.1 x (5 x 100): the base design has every heat exchanger at its "
    "upper bound (the paper's Table 3 starts from a GA initial population instead).",
)

REFERENCE = Reference(
    source="Docimo et al., control co-design of a power-split HEV with MPC",
    designs=PAPER,
    reductions=PAPER_TABLE5,
    weights={"J_st": 0.5, "J_sc": 0.5, "J_en": 0.5, "J_size": 0.5},
    plant_symbols=tuple(f"θc,{k}" for k in range(1, 7)),
    controller_symbols={"dt_s": "phi1", "epsilon": "phi2", "tracking_weight": "phi3"},
    validation=VALIDATION,
    validation_other_bounds="within bounds",
    validation_title="Section V.B validation: base design over UDDS",
    validation_notes=VALIDATION_NOTES,
)
