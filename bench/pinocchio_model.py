"""Apollo as Pinocchio models, loaded from the URDF that ApolloModel exports.

Pinocchio (the ``pin`` wheel, imported as ``pinocchio``) is a dev/bench-only
comparator: never a runtime dependency. Nothing is rebuilt by hand here: the
models come from ``model.to_urdf()`` through Pinocchio's URDF parser, so they
test the export as much as our kinematics.

* ``chain``: the whole URDF, six joints, every body with its own mass
  properties (links 1-6 and the probe): Kinematics.chain_gravity_torque and
  chain_mass_matrix compute this one.
* ``arm``: the arm as Kinematics models it (the passive wrist passes only a
  force at W): the same URDF with the passive bodies' inertias replaced by
  their total mass as a point at W on link 3, joints 4-6 locked
  (``buildReducedModel``): gravity_torque, mass_matrix, coriolis_torque.

Frames: ``wrist_centre`` is W, ``probe_tip`` is T. Used by
tests/python/test_urdf.py (agreement to 1e-12) and
bench/report.py (per-call cost through Python). bench/pinocchio/
bench_pinocchio.cpp builds the same arm in C++ from the DH table (Pinocchio's
C++ URDF parser needs its compiled library; the header-only build has none).
"""

from __future__ import annotations

import numpy as np


def load_chain(model):
    """The exported URDF as a Pinocchio model, with the model's gravity."""
    import pinocchio as pin

    chain = pin.buildModelFromXML(model.to_urdf())
    chain.gravity.linear = np.asarray(model.gravity, dtype=float)
    return chain


def lumped_arm(model, chain):
    """The arm of Kinematics: passive bodies as their mass at W, joints 4-6 locked."""
    import pinocchio as pin

    lumped = chain.copy()
    passive = [lumped.getJointId(f"joint{i}") for i in (4, 5, 6)]
    for joint in passive:
        lumped.inertias[joint] = pin.Inertia.Zero()
    wrist = lumped.frames[lumped.getFrameId("wrist_centre")]
    joint3 = lumped.getJointId("joint3")
    assert wrist.parentJoint == joint3
    lumped.inertias[joint3] = lumped.inertias[joint3] + pin.Inertia(
        model.passive_mass_kg, wrist.placement.translation, np.zeros((3, 3)))
    return pin.buildReducedModel(lumped, passive, pin.neutral(lumped))


class PinocchioApollo:
    """Our API's queries, each one minimal Pinocchio call (q: 3 active joints, or 6)."""

    def __init__(self, model):
        import pinocchio as pin

        self.pin = pin
        self.chain = load_chain(model)
        self.arm = lumped_arm(model, self.chain)
        self.wrist_frame = self.arm.getFrameId("wrist_centre")
        self.tip_frame = self.chain.getFrameId("probe_tip")
        self.chain_wrist_frame = self.chain.getFrameId("wrist_centre")
        self.arm_data = self.arm.createData()
        self.chain_data = self.chain.createData()
        self.arm_no_gravity = self.arm.copy()
        self.arm_no_gravity.gravity.linear = np.zeros(3)
        self.no_gravity_data = self.arm_no_gravity.createData()

    def wrist_position(self, q3):
        pin = self.pin
        pin.forwardKinematics(self.arm, self.arm_data, q3)
        return pin.updateFramePlacement(self.arm, self.arm_data, self.wrist_frame).translation

    def tip_position(self, q6):
        pin = self.pin
        pin.forwardKinematics(self.chain, self.chain_data, q6)
        return pin.updateFramePlacement(self.chain, self.chain_data, self.tip_frame).translation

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

    # The whole chain (6 joints, every body).
    def chain_gravity_torque(self, q6):
        return self.pin.computeGeneralizedGravity(self.chain, self.chain_data, q6)

    def chain_mass_matrix(self, q6):
        M = np.array(self.pin.crba(self.chain, self.chain_data, q6))
        return np.triu(M) + np.triu(M, 1).T

    def forward_dynamics(self, q3, qd3, tau3):
        return self.pin.aba(self.arm, self.arm_data, q3, qd3, tau3)
