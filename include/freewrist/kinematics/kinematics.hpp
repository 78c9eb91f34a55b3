// Kinematics and dynamics of Apollo, on Orocos KDL.
//
// Model / Data split: the Kinematics object owns its KDL chains by value and
// every solver and joint array it needs, sized once in the constructor. The
// query methods are therefore non-const (they write into that workspace),
// allocate nothing, throw nothing, and are not thread-safe: use one
// Kinematics per thread. All vectors are in the robot base frame (prefix O_).
//
// Non-finite joint angles propagate to non-finite outputs; callers on the
// real-time path check their inputs first (the Supervisor does).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>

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

class Kinematics {
 public:
  /// Validates the model (throws ConfigError) and preallocates every solver.
  explicit Kinematics(const ApolloModel& model);
  Kinematics(const Kinematics& other);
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
  Eigen::Isometry3d frame_in_base(int frame_index, const Vector6d& q);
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

  /// Passive angles (q4, q5, q6) that point the probe along O_axis (any
  /// length > 0) with the arm at q_active. Of the two solutions the one
  /// nearest q_passive_reference (angle-wrapped) is returned; q6 (the roll
  /// about the probe axis, which does not move the axis) keeps its reference
  /// value. See WristIkStatus for the singular and unreachable cases.
  WristIkStatus passive_angles_for_axis(const Eigen::Vector3d& q_active, const Eigen::Vector3d& O_axis,
                                        const Eigen::Vector3d& q_passive_reference,
                                        Eigen::Vector3d& q_passive_out);

 private:
  void load_active(const Eigen::Vector3d& q_active);
  void load_all(const Vector6d& q);

  ApolloModel model_;
  // Chains first: the solvers below keep references to them.
  KDL::Chain arm_chain_;   // joints 1-3, then a fixed segment to W carrying the payload
  KDL::Chain full_chain_;  // joints 1-6, then a fixed segment to the probe tip
  KDL::ChainFkSolverPos_recursive arm_fk_;
  KDL::ChainJntToJacSolver arm_jacobian_solver_;
  KDL::ChainDynParam arm_dynamics_;
  KDL::ChainFkSolverPos_recursive full_fk_;
  KDL::JntArray q_arm_, qd_arm_, q_full_, torque_arm_;
  KDL::Jacobian arm_jacobian_;
  KDL::JntSpaceInertiaMatrix arm_mass_;
  KDL::Frame frame_;
};

}  // namespace freewrist
