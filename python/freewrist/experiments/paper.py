"""The paper's figures (Chalard, Fazel and Vitrani 2021), for orientation only:
their robot and phantom, not our simulator. docs/estimation.md."""

from .. import _core as core

# Reconstruction, mean and std of |error| (mm), a-posteriori (Sec. 3.3-3.4).
RECONSTRUCTION_MM = {
    ("movement 1", "alam"): (0.721, 1.09),
    ("movement 1", "broyden"): (0.257, 0.477),
    ("movement 2", "alam"): (0.232, 0.314),
    ("movement 2", "broyden"): (0.235, 0.191),
    ("movement 2", "fixed"): (16.4, 2.9),
}

# Open-loop targeting (Sec. 4): Table 2 (10 mm moves) and Figure 11 (24 moves).
TABLE2_10MM = {"alam": (0.81, 8.1), "fixed": (2.36, 23.6)}  # mean error mm, relative error %
FIGURE11_ACCURACY = {"broyden": 91.1, "fixed": 79.3}  # mean accuracy %, 20 / 28.3 mm moves

# Closed loop at T (Sec. 4.3, Figure 13): zero final error, ~5x faster with the updated J,
# instantaneous rotation centre moving within a ~2 cm wide area.
CLOSED_LOOP_SPEEDUP = 5.0
ICR_AREA_MM = 20.0

# The paper's parameters (Sec. 3.2).
J_INIT = core.PAPER_J_INIT                  # diag(-0.15, 1, -0.15), defined once in C++ (estimator.hpp)
FIXED_LEVER_ARM_J = core.PAPER_FIXED_RCM_J  # diag(-1.55, 1, -1.55)
R_EPS_M = 1e-4
LAMBDA = 0.6
ALPHA = 0.5
# As keyword arguments of freewrist.replay.make_estimator (each estimator takes the ones it has).
PARAMS = {"r_eps": R_EPS_M, "alpha": ALPHA, "lam": LAMBDA}
