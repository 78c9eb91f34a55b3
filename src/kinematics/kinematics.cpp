#include "freewrist/kinematics/kinematics.hpp"

#include <cmath>
#include <limits>

#include <kdl/frames.hpp>
#include <kdl/segment.hpp>

#include "freewrist/linalg.hpp"

namespace freewrist {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Modified DH with KDL (BUILD-NOTES): KDL applies a segment's joint before its
// tip frame, so the revolute axis must be z of the DH frame, placed at its origin.
KDL::Segment dh_segment(const ModifiedDhRow& row, const std::string& name, const KDL::RigidBodyInertia& inertia) {
  const KDL::Frame f = KDL::Frame::DH_Craig1989(row.a_prev_m, row.alpha_prev_rad, row.d_m, row.theta_offset_rad);
  return KDL::Segment(name, KDL::Joint(name, f.p, f.M.UnitZ(), KDL::Joint::RotAxis), f, inertia);
}

KDL::RigidBodyInertia to_kdl(const LinkInertia& link) {
  const Eigen::Matrix3d& i = link.inertia_about_com_kg_m2;
  return KDL::RigidBodyInertia(
      link.mass_kg, KDL::Vector(link.center_of_mass_m.x(), link.center_of_mass_m.y(), link.center_of_mass_m.z()),
      KDL::RotationalInertia(i(0, 0), i(1, 1), i(2, 2), i(0, 1), i(0, 2), i(1, 2)));
}

KDL::Chain build_arm_chain(const ApolloModel& model) {
  KDL::Chain chain;
  for (int i = 0; i < kNumActiveJoints; ++i)
    chain.addSegment(dh_segment(model.dh[i], "joint" + std::to_string(i + 1), to_kdl(model.links[i])));
  // Frame 3 -> W (frame 4 at q4 = 0). W lies on the q4 axis, so it does not move with q4.
  const ModifiedDhRow& row4 = model.dh[3];
  const KDL::Frame to_wrist =
      KDL::Frame::DH_Craig1989(row4.a_prev_m, row4.alpha_prev_rad, row4.d_m, row4.theta_offset_rad);
  chain.addSegment(KDL::Segment("wrist_centre", KDL::Joint(KDL::Joint::Fixed), to_wrist,
                                KDL::RigidBodyInertia(model.wrist_payload_mass_kg)));
  return chain;
}

KDL::Chain build_full_chain(const ApolloModel& model) {
  KDL::Chain chain;
  for (int i = 0; i < kNumJoints; ++i)
    chain.addSegment(dh_segment(model.dh[i], "joint" + std::to_string(i + 1), KDL::RigidBodyInertia::Zero()));
  const Eigen::Vector3d& tip = model.probe_tip_in_frame6_m;
  chain.addSegment(KDL::Segment("probe_tip", KDL::Joint(KDL::Joint::Fixed),
                                KDL::Frame(KDL::Vector(tip.x(), tip.y(), tip.z()))));
  return chain;
}

KDL::Vector to_kdl(const Eigen::Vector3d& v) { return KDL::Vector(v.x(), v.y(), v.z()); }
Eigen::Vector3d to_eigen(const KDL::Vector& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

Eigen::Matrix3d to_eigen(const KDL::Rotation& r) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = r(i, j);
  return m;
}

double wrap_angle(double a) { return std::remainder(a, 2.0 * kPi); }

const ApolloModel& validated(const ApolloModel& model) {
  model.validate();
  return model;
}

}  // namespace

const char* to_string(WristIkStatus status) {
  switch (status) {
    case WristIkStatus::kOk: return "ok";
    case WristIkStatus::kSingular: return "singular";
    case WristIkStatus::kUnreachable: return "unreachable";
    case WristIkStatus::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

Kinematics::Kinematics(const ApolloModel& model)
    : model_(validated(model)),
      arm_chain_(build_arm_chain(model_)),
      full_chain_(build_full_chain(model_)),
      arm_fk_(arm_chain_),
      arm_jacobian_solver_(arm_chain_),
      arm_dynamics_(arm_chain_, to_kdl(model_.gravity_in_base_m_s2)),
      full_fk_(full_chain_),
      q_arm_(kNumActiveJoints),
      qd_arm_(kNumActiveJoints),
      q_full_(kNumJoints),
      torque_arm_(kNumActiveJoints),
      arm_jacobian_(kNumActiveJoints),
      arm_mass_(kNumActiveJoints) {}

Kinematics::Kinematics(const Kinematics& other) : Kinematics(other.model_) {}

void Kinematics::load_active(const Eigen::Vector3d& q_active) {
  for (int i = 0; i < kNumActiveJoints; ++i) q_arm_(i) = q_active(i);
}

void Kinematics::load_all(const Vector6d& q) {
  for (int i = 0; i < kNumJoints; ++i) q_full_(i) = q(i);
}

Eigen::Vector3d Kinematics::wrist_position(const Eigen::Vector3d& q_active) {
  load_active(q_active);
  arm_fk_.JntToCart(q_arm_, frame_);
  return to_eigen(frame_.p);
}

Eigen::Matrix3d Kinematics::wrist_base_rotation(const Eigen::Vector3d& q_active) {
  load_active(q_active);
  arm_fk_.JntToCart(q_arm_, frame_);
  return to_eigen(frame_.M);
}

Eigen::Vector3d Kinematics::tip_position(const Vector6d& q) {
  load_all(q);
  full_fk_.JntToCart(q_full_, frame_);
  return to_eigen(frame_.p);
}

Eigen::Vector3d Kinematics::probe_axis(const Vector6d& q) {
  const Eigen::Vector3d O_W = wrist_position(q.head<3>());
  const Eigen::Vector3d O_T = tip_position(q);
  return (O_T - O_W).normalized();
}

Eigen::Isometry3d Kinematics::frame_in_base(int frame_index, const Vector6d& q) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  if (frame_index < 0 || frame_index > kNumJoints + 1) return pose;
  if (frame_index == 0) return pose;
  load_all(q);
  full_fk_.JntToCart(q_full_, frame_, frame_index);
  pose.linear() = to_eigen(frame_.M);
  pose.translation() = to_eigen(frame_.p);
  return pose;
}

Eigen::Matrix3d Kinematics::wrist_jacobian(const Eigen::Vector3d& q_active) {
  load_active(q_active);
  arm_jacobian_solver_.JntToJac(q_arm_, arm_jacobian_);
  return arm_jacobian_.data.topRows<3>();
}

double Kinematics::condition_number(const Eigen::Matrix3d& matrix) { return linalg::condition_number(matrix); }

Eigen::Vector3d Kinematics::gravity_torque(const Eigen::Vector3d& q_active) {
  load_active(q_active);
  arm_dynamics_.JntToGravity(q_arm_, torque_arm_);
  return torque_arm_.data.head<3>();
}

Eigen::Matrix3d Kinematics::mass_matrix(const Eigen::Vector3d& q_active) {
  load_active(q_active);
  arm_dynamics_.JntToMass(q_arm_, arm_mass_);
  return arm_mass_.data.topLeftCorner<3, 3>();
}

Eigen::Vector3d Kinematics::coriolis_torque(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active) {
  load_active(q_active);
  for (int i = 0; i < kNumActiveJoints; ++i) qd_arm_(i) = qd_active(i);
  arm_dynamics_.JntToCoriolis(q_arm_, qd_arm_, torque_arm_);
  return torque_arm_.data.head<3>();
}

WristIkStatus Kinematics::passive_angles_for_axis(const Eigen::Vector3d& q_active, const Eigen::Vector3d& O_axis,
                                                  const Eigen::Vector3d& q_passive_reference,
                                                  Eigen::Vector3d& q_passive_out) {
  const double length = O_axis.norm();
  if (!q_active.allFinite() || !O_axis.allFinite() || !q_passive_reference.allFinite() || !(length > 1e-12))
    return WristIkStatus::kInvalidInput;

  // In frame 4 at q4 = 0 (call it 4'), z6 = Rz(q4) v(q5) with
  // v = Rx(alpha_4) Rz(q5) Rx(alpha_5) e_z. Rows 5 and 6 of the table fix the
  // offsets; with the default alphas v = (-sin q5, cos q5 / sqrt2, -cos q5 / sqrt2).
  const Eigen::Matrix3d R_O_4p = wrist_base_rotation(q_active);
  const Eigen::Vector3d axis_4p = R_O_4p.transpose() * (O_axis / length);
  const double a4 = model_.dh[4].alpha_prev_rad;
  const double a5 = model_.dh[5].alpha_prev_rad;
  // v(q5) = Rx(a4) Rz(q5 + off5) Rx(a5) e_z; write Rx(a5) e_z = (0, -sin a5, cos a5) = (0, p, r).
  // Rz(t)(0, p, r) = (-p sin t, p cos t, r);  then Rx(a4): z = sin a4 * p cos t + cos a4 * r.
  const double p = -std::sin(a5);
  const double r = std::cos(a5);
  const double zc = std::sin(a4) * p;  // coefficient of cos t in v_z
  const double z0 = std::cos(a4) * r;  // constant part of v_z
  WristIkStatus status = WristIkStatus::kOk;
  double cos_t = 0.0;
  if (std::abs(zc) < 1e-12) {
    // Degenerate table (z6 cannot leave a fixed cone); not the Apollo wrist.
    return WristIkStatus::kInvalidInput;
  }
  cos_t = (axis_4p.z() - z0) / zc;
  if (cos_t > 1.0 + 1e-12 || cos_t < -1.0 - 1e-12) {
    status = WristIkStatus::kUnreachable;
  } else if (std::abs(std::abs(cos_t) - 1.0) <= 1e-9) {
    status = WristIkStatus::kSingular;
  }
  cos_t = std::max(-1.0, std::min(1.0, cos_t));
  const double t_magnitude = std::acos(cos_t);
  const double offset5 = model_.dh[4].theta_offset_rad;

  // With the unreachable case clamped, the lateral part of the target is the
  // direction of axis_4p's (x, y); its azimuth fixes q4.
  const double azimuth_target = std::atan2(axis_4p.y(), axis_4p.x());
  double best_cost = std::numeric_limits<double>::infinity();
  for (const double sign : {1.0, -1.0}) {
    const double t = sign * t_magnitude;  // t = q5 + offset5
    // v before Rz(q4): x = -p sin t, y = cos a4 * p cos t - sin a4 * r
    const double vx = -p * std::sin(t);
    const double vy = std::cos(a4) * p * std::cos(t) - std::sin(a4) * r;
    // R_O_4p already holds the q4 offset, so q4 itself is the remaining turn.
    const double q4 = wrap_angle(azimuth_target - std::atan2(vy, vx));
    const double q5 = wrap_angle(t - offset5);
    const double cost = std::abs(wrap_angle(q4 - q_passive_reference(0))) +
                        std::abs(wrap_angle(q5 - q_passive_reference(1)));
    if (cost < best_cost) {
      best_cost = cost;
      q_passive_out(0) = q4;
      q_passive_out(1) = q5;
    }
  }
  q_passive_out(2) = q_passive_reference(2);
  return status;
}

}  // namespace freewrist
