// Kinematics and dynamics of Apollo: forward kinematics, the wrist Jacobian,
// gravity, mass matrix and Coriolis torques, the passive wrist's inverse.
//
// The constructor builds the arm's kinematic chains from the modified-DH
// table (docs/model.md) with Orocos KDL, privately (src/kinematics/kdl_chains.hpp),
// and reads from them once their fixed segment placements and the bodies'
// mass properties, in fixed-size Eigen types. Every query then evaluates
// fixed-size recursions (forward kinematics, geometric Jacobian,
// Newton-Euler, composite inertia) into a workspace sized once: KDL's own
// solvers compute the same quantities to ~1e-15
// (tests/cpp/test_rt_dynamics.cpp checks it against them) at 3 to 10 times
// the cost, because they are generic over dynamic sizes (docs/benchmarks.md).
// The query methods are non-const (they write into the workspace), allocate
// nothing, throw nothing, and are not thread-safe: use one Kinematics per
// thread. All vectors are in the robot base frame (prefix O_).
//
// Non-finite joint angles propagate to non-finite outputs; callers on the
// real-time path check their inputs first (the Supervisor does).
#pragma once

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

/// Outcome of solving the passive wrist angles for a probe axis.
enum class WristIkStatus : int {
  kOk = 0,
  /// The axis is on the border of the reachable set (within 1e-9 of
  /// angle(axis, z4) = 45 or 135 deg): q5 = 0 or pi, the two branches merge
  /// and the map (q4, q5) -> axis loses rank; the solution is still exact.
  kSingular = 1,
  /// The axis makes less than 45 deg (or more than 135 deg) with z4: the
  /// -pi/4 wrist cannot point the probe there. The output is the nearest
  /// reachable axis on the border (the mechanical stop the probe would rest on).
  kUnreachable = 2,
  /// Non-finite or zero-length input: the output is left unchanged.
  kInvalidInput = 3,
};

const char* to_string(WristIkStatus status);

/// What a control tick needs of the kinematics at one state, from one pass.
struct ArmKinematics {
  Eigen::Vector3d O_W = Eigen::Vector3d::Zero();                 // the wrist centre
  Eigen::Vector3d O_T = Eigen::Vector3d::Zero();                 // the probe tip
  Eigen::Matrix3d wrist_jacobian = Eigen::Matrix3d::Identity();  // J_W = dW/dq
  Eigen::Vector3d gravity_torque = Eigen::Vector3d::Zero();      // g(q)
};

/// Everything the arm's equations of motion need at one state, from one pass:
/// M(q) qdd + C(q, qd) qd + g(q) = tau + J_W^T f_W.
struct ArmDynamics {
  Eigen::Matrix3d mass_matrix = Eigen::Matrix3d::Identity();  // M(q), symmetric positive definite
  /// C(q, qd) qd + g(q): the torque that gives zero joint acceleration.
  Eigen::Vector3d bias_torque = Eigen::Vector3d::Zero();
  Eigen::Matrix3d wrist_jacobian = Eigen::Matrix3d::Identity();  // J_W = dW/dq
  Eigen::Vector3d O_W = Eigen::Vector3d::Zero();                // the wrist centre
};

class Kinematics {
 public:
  /// Validates the model (throws ConfigError) and preallocates every solver.
  explicit Kinematics(const ApolloModel& model);
  Kinematics(const Kinematics& other) = default;
  Kinematics& operator=(const Kinematics&) = delete;

  const ApolloModel& model() const { return model_; }

  /// Wrist centre W from q1..q3 (W does not depend on the passive joints).
  Eigen::Vector3d wrist_position(const Eigen::Vector3d& q_active);
  /// Probe tip T from q1..q6.
  Eigen::Vector3d tip_position(const Vector6d& q);
  /// Unit vector from W towards T.
  Eigen::Vector3d probe_axis(const Vector6d& q);
  /// Pose of frame i (0 = base .. 6) in the base frame; i = 7 is the probe tip
  /// frame (frame 6 translated to T). Out-of-range i returns the identity.
  Eigen::Isometry3d frame_in_base(const Vector6d& q, int frame_index);
  /// Rotation base -> frame 4 at q4 = 0: its z axis is the q4 axis (z4).
  Eigen::Matrix3d wrist_base_rotation(const Eigen::Vector3d& q_active);

  /// J_W = dW/d(q1, q2, q3), 3x3, base frame.
  Eigen::Matrix3d wrist_jacobian(const Eigen::Vector3d& q_active);
  /// 2-norm condition number of a 3x3 matrix (infinity when singular).
  static double condition_number(const Eigen::Matrix3d& matrix);

  /// Joint torques that hold the arm against gravity (links + wrist payload).
  Eigen::Vector3d gravity_torque(const Eigen::Vector3d& q_active);
  /// Joint-space inertia matrix of the motorised joints.
  Eigen::Matrix3d mass_matrix(const Eigen::Vector3d& q_active);
  /// Coriolis and centrifugal torques C(q, qd) qd.
  Eigen::Vector3d coriolis_torque(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active);
  /// M, C qd + g, J_W and W together, sharing one forward pass (the simulated
  /// plant's step): the same values as mass_matrix(), coriolis_torque() +
  /// gravity_torque(), wrist_jacobian() and wrist_position() to ~1e-15.
  void dynamics(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active, ArmDynamics& out) noexcept;

  /// The whole chain's rigid-body gravity torque (joints 1-6, every body with
  /// its own mass properties: what a URDF-based tool computes). Joints 1-3
  /// also carry the moment of the probe's weight about W, which the arm's
  /// gravity_torque() leaves to the tissue; joints 4-6 get the moments the
  /// tissue or the hand must supply: the passive part equals the gradient of
  /// the tissue's probe weight (ProbeWeightConfig::of) in the joint angles.
  Vector6d chain_gravity_torque(const Vector6d& q);
  /// The whole chain's joint-space inertia matrix (6 x 6).
  Matrix6d chain_mass_matrix(const Vector6d& q);

  /// Forward dynamics of the arm: qdd from M qdd + C(q, qd) qd + g(q) = tau +
  /// J_W^T O_force_at_W (the passive wrist passes only a force at W). From one
  /// dynamics() pass and a Cholesky solve of M; non-finite in, non-finite out.
  Eigen::Vector3d forward_dynamics(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active,
                                   const Eigen::Vector3d& tau, const Eigen::Vector3d& O_force_at_W) noexcept;

  /// W, T, J_W and g(q) together, sharing one forward pass (a tick's
  /// kinematics): the same values as the four separate calls to ~1e-15.
  void kinematics(const Vector6d& q, ArmKinematics& out) noexcept;

  /// Passive angles (q4, q5, q6) that point the probe along O_axis (any
  /// length > 0) with the arm at q_active. Of the two solutions the one
  /// nearest q_passive_reference (angle-wrapped) is returned; q6 (the roll
  /// about the probe axis, which does not move the axis) keeps its reference
  /// value. See WristIkStatus for the singular and unreachable cases.
  WristIkStatus passive_angles_for_axis(const Eigen::Vector3d& q_active, const Eigen::Vector3d& O_axis,
                                        const Eigen::Vector3d& q_passive_reference,
                                        Eigen::Vector3d& q_passive_out);

 private:
  /// A segment's fixed placement: parent frame -> its frame at joint angle 0.
  struct Placement {
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
  };
  /// A rigid body carried by a motorised joint (its mass properties in that joint's frame).
  struct Body {
    int joint = 0;
    double mass_kg = 0.0;
    Eigen::Vector3d com = Eigen::Vector3d::Zero();
    Eigen::Matrix3d inertia_about_com = Eigen::Matrix3d::Zero();
  };
  static constexpr int kNumBodies = kNumActiveJoints + 1;  // links 1-3 and the passive mass at W

  /// Frames 1..3 (R_, o_) and W, R_O_4' (frame 4 at q4 = 0) of the arm at q_active.
  void arm_frames(const Eigen::Vector3d& q_active) noexcept;
  /// The arm's frames, then frames 4..n of the full chain (n <= 6) into R_, o_.
  void full_frames(const Vector6d& q, int last_frame) noexcept;
  /// Bodies' centres of mass and inertias in the base frame (after arm_frames).
  void body_state() noexcept;
  /// g(q) from the frames of arm_frames (centres of mass computed here).
  Eigen::Vector3d gravity_from_frames() const noexcept;
  /// Recursive Newton-Euler with zero joint acceleration (after arm_frames,
  /// body_state): C(q, qd) qd, plus g(q) when base_acceleration = -gravity.
  Eigen::Vector3d newton_euler(const Eigen::Vector3d& qd, const Eigen::Vector3d& base_acceleration) const noexcept;
  Eigen::Matrix3d composite_mass_matrix() const noexcept;
  Eigen::Matrix3d jacobian_at_wrist() const noexcept;

  ApolloModel model_;
  // Read once from the KDL chains of the model.
  std::array<Placement, kNumJoints> joint_placement_;
  Placement wrist_placement_;  // frame 3 -> W (frame 4 at q4 = 0)
  Placement tip_placement_;    // frame 6 -> the probe tip
  std::array<Body, kNumBodies> bodies_;
  std::array<Body, kNumJoints + 1> chain_bodies_;  // links 1-6 and the probe
  // Workspace: frames 1..6 (index i - 1) in the base frame.
  std::array<Eigen::Matrix3d, kNumJoints> R_;
  std::array<Eigen::Vector3d, kNumJoints> o_;
  Eigen::Matrix3d R_wrist_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d O_W_ = Eigen::Vector3d::Zero();
  std::array<Eigen::Vector3d, kNumBodies> O_com_;
  std::array<Eigen::Matrix3d, kNumBodies> O_inertia_;
};

}  // namespace freewrist
