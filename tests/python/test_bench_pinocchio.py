"""Pinocchio (the ``pin`` wheel, a dev-only comparator in requirements-dev.txt),
built on the same modified-DH placements and mass properties, agrees with our
kinematics and dynamics to 1e-12: W, T, J_W, gravity, M and C(q, qd) qd, at
random states and for a modified robot. The benchmark (bench/report.py)
compares their costs; this test makes sure they compute the same thing."""

import sys
from pathlib import Path

import numpy as np
import pytest

import freewrist as fw

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
from pinocchio_model import PinocchioApollo  # noqa: E402

import pinocchio  # noqa: E402,F401  (pin is in requirements-dev.txt: this test never skips)


@pytest.mark.parametrize("variant", ["apollo", "modified"])
def test_pinocchio_agrees_with_ours_to_1e_12(variant):
    model = fw.ApolloModel()
    if variant == "modified":
        model = fw.ApolloModel(wrist_payload_mass=1.1, gravity=[0.5, -0.3, -9.8],
                               probe_tip_in_frame6=[0.01, 0.0, 0.3])
        dh = np.array(model.dh)
        dh[1, 3] = 0.3   # a theta offset
        dh[2, 2] = 0.02  # a d offset
        model.dh = dh
    ours = fw.Kinematics(model)
    ref = PinocchioApollo(model)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(300):
        q = rng.uniform(-3.0, 3.0, 6)
        qa, qd = q[:3], rng.uniform(-2.0, 2.0, 3)
        pairs = [
            (ours.wrist_position(qa), ref.wrist_position(qa)),
            (ours.tip_position(q), ref.tip_position(q)),
            (ours.wrist_jacobian(qa), ref.wrist_jacobian(qa)),
            (ours.gravity_torque(qa), ref.gravity_torque(qa)),
            (ours.mass_matrix(qa), ref.mass_matrix(qa)),
            (ours.coriolis_torque(qa, qd), ref.coriolis_torque(qa, qd)),
        ]
        for a, b in pairs:
            worst = max(worst, float(np.max(np.abs(np.asarray(a) - np.asarray(b)))))
    assert worst < 1e-12, worst
