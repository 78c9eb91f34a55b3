// The Apollo robot's unchanging description: geometry, inertia, limits, sensors.
//
// Units: metres, radians, kilograms, seconds, newtons. Frames follow the
// modified Denavit-Hartenberg convention (Craig 1989): frame i relative to
// frame i-1 is Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i).
// Joints 1-3 are motorised and place the wrist centre W; joints 4-6 are a
// passive spherical wrist whose axes meet at W. See docs/model.md and
// docs/model.md for where each default value comes from.
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

#include "freewrist/config_error.hpp"

namespace freewrist {

inline constexpr int kNumActiveJoints = 3;   // motorised: shoulder (2) and elbow
inline constexpr int kNumPassiveJoints = 3;  // the free spherical wrist
inline constexpr int kNumJoints = kNumActiveJoints + kNumPassiveJoints;

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// One row of the modified-DH table: frame i relative to frame i-1.
struct ModifiedDhRow {
  double alpha_prev_rad = 0.0;  // alpha_{i-1}
  double a_prev_m = 0.0;        // a_{i-1}
  double d_m = 0.0;             // d_i
  double theta_offset_rad = 0.0;  // theta_i = q_i + offset
};

/// Mass properties of one link, expressed in that link's own DH frame.
struct LinkInertia {
  double mass_kg = 0.0;
  Eigen::Vector3d center_of_mass_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia_about_com_kg_m2 = Eigen::Matrix3d::Zero();
};

struct JointLimits {
  double position_min_rad = 0.0;
  double position_max_rad = 0.0;
  double velocity_max_rad_s = 0.0;
  double torque_max_nm = 0.0;  // motor torque limit; 0 for the passive joints
};

/// The robot description. Default-constructed, it is the Apollo prototype
/// of docs/model.md with the documented plausible mass properties.
struct ApolloModel {
  ApolloModel();

  std::array<ModifiedDhRow, kNumJoints> dh;
  /// Probe tip T in frame 6 (the probe is rigid and fixed to frame 6).
  Eigen::Vector3d probe_tip_in_frame6_m;
  /// Links 1..3, each in its own frame (the links moved by the motors).
  std::array<LinkInertia, kNumActiveJoints> links;
  /// Links 4..6: the passive wrist's gimbal, each in its own frame. Their
  /// centres of mass are at W (validated: a balanced gimbal), so their weight
  /// has no moment about W.
  std::array<LinkInertia, kNumPassiveJoints> wrist_links;
  /// The probe, a rigid body fixed to frame 6 (expressed in frame 6). Its
  /// centre of mass lies on the probe axis W -> T (validated).
  LinkInertia probe;
  std::array<JointLimits, kNumJoints> joint_limits;
  /// Encoder counts per joint revolution (after the gearbox).
  std::array<double, kNumJoints> encoder_counts_per_rev;
  /// Gravity in the robot base frame (z up when the base is level).
  Eigen::Vector3d gravity_in_base_m_s2;

  /// Throws ConfigError naming the first invalid field.
  void validate() const;

  /// Encoder resolution of joint i in radians.
  double encoder_resolution_rad(int joint_index) const;
  /// Distance from W to the tip (the probe length L).
  double probe_length_m() const { return probe_tip_in_frame6_m.norm(); }
  /// Everything the passive wrist carries (links 4-6 and the probe). The wrist
  /// passes only a force to the arm at W, so the arm's dynamics (Kinematics)
  /// carry this mass as a point at W; the moment of the probe's weight about
  /// W is the tissue's or the clinician's hand's (ProbeWeightConfig::of).
  double passive_mass_kg() const;
  /// Distance from W of the probe's centre of mass, along the probe.
  double probe_center_of_mass_distance_m() const;
};

/// The documented nominal working pose (see docs/model.md): the probe points
/// horizontally along +x of the base into the patient, W sits 0.2 m before
/// the orifice, J_W is well conditioned and every joint is far from its limits.
struct NominalPose {
  static Eigen::Vector3d active_joints_rad();   // q1..q3
  static Vector6d joints_rad();                 // q1..q6 that realise the probe axis +x
  static Eigen::Vector3d probe_axis_in_base();  // unit vector W -> T
  /// Orifice point of the default scenarios: 0.2 m from W along the probe.
  static constexpr double kWristToOrificeM = 0.20;
};

}  // namespace freewrist
