"""Apollo as a Pinocchio model, built from the same ApolloModel as ours.

Pinocchio (the ``pin`` wheel, imported as ``pinocchio``) is a dev/bench-only
comparator: never a runtime dependency. The placements are the modified-DH
ones of our KDL chain (BUILD-NOTES): joint i sits at
F_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Tz(d_i) Rz(offset_i) of its parent and turns
about its own z axis; link inertias are in the joint frames; the wrist
payload is a point mass at W carried by link 3; W and the probe tip are
frames. bench/pinocchio/bench_pinocchio.cpp builds the same model in C++.
Used by tests/python/test_bench_pinocchio.py (agreement to 1e-12) and
bench/report.py (per-call cost through Python).
"""

from __future__ import annotations

import numpy as np


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _placement(pin, row):
    alpha, a, d, offset = row
    R = _rx(alpha) @ _rz(offset)
    return pin.SE3(R, _rx(alpha) @ np.array([a, 0.0, d]))


class PinocchioApollo:
    """The arm (joints 1-3, W frame, link inertias, payload) and the full chain (joints 1-6, tip frame)."""

    def __init__(self, model):
        import pinocchio as pin

        self.pin = pin
        dh = np.asarray(model.dh, dtype=float)
        masses = np.asarray(model.link_masses, dtype=float)
        coms = np.asarray(model.link_centers_of_mass, dtype=float)
        inertias = np.asarray(model.link_inertias, dtype=float)

        self.arm = pin.Model()
        self.arm.gravity.linear = np.asarray(model.gravity, dtype=float)
        parent = 0
        for i in range(3):
            parent = self.arm.addJoint(parent, pin.JointModelRZ(), _placement(pin, dh[i]), f"joint{i + 1}")
            self.arm.appendBodyToJoint(parent, pin.Inertia(masses[i], coms[i], inertias[i]), pin.SE3.Identity())
        to_wrist = _placement(pin, dh[3])
        self.arm.appendBodyToJoint(parent, pin.Inertia(model.wrist_payload_mass, to_wrist.translation, np.zeros((3, 3))),
                                   pin.SE3.Identity())
        self.wrist_frame = self.arm.addFrame(pin.Frame("W", parent, to_wrist, pin.FrameType.OP_FRAME))

        self.full = pin.Model()
        parent = 0
        for i in range(6):
            parent = self.full.addJoint(parent, pin.JointModelRZ(), _placement(pin, dh[i]), f"joint{i + 1}")
        tip = pin.SE3(np.eye(3), np.asarray(model.probe_tip_in_frame6, dtype=float))
        self.tip_frame = self.full.addFrame(pin.Frame("T", parent, tip, pin.FrameType.OP_FRAME))

        self.arm_data = self.arm.createData()
        self.full_data = self.full.createData()
        self.arm_no_gravity = self.arm.copy()
        self.arm_no_gravity.gravity.linear = np.zeros(3)
        self.no_gravity_data = self.arm_no_gravity.createData()

    # One call each, as our API (q: 3 active joints, or 6).
    def wrist_position(self, q3):
        pin = self.pin
        pin.forwardKinematics(self.arm, self.arm_data, q3)
        return pin.updateFramePlacement(self.arm, self.arm_data, self.wrist_frame).translation

    def tip_position(self, q6):
        pin = self.pin
        pin.forwardKinematics(self.full, self.full_data, q6)
        return pin.updateFramePlacement(self.full, self.full_data, self.tip_frame).translation

    def wrist_jacobian(self, q3):
        pin = self.pin
        J = pin.computeFrameJacobian(self.arm, self.arm_data, q3, self.wrist_frame, pin.LOCAL_WORLD_ALIGNED)
        return J[:3, :]

    def gravity_torque(self, q3):
        return self.pin.computeGeneralizedGravity(self.arm, self.arm_data, q3)

    def mass_matrix(self, q3):
        M = np.array(self.pin.crba(self.arm, self.arm_data, q3))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_torque(self, q3, qd3):
        return self.pin.rnea(self.arm_no_gravity, self.no_gravity_data, q3, qd3, np.zeros(3))
