#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/angles.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <kdl/frames.hpp>
#include <kdl/segment.hpp>

#include "freewrist/linalg.hpp"
#include "kdl_chains.hpp"

namespace freewrist {
namespace {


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

namespace {

Eigen::Matrix3d rotation_of(const KDL::Frame& f) { return to_eigen(f.M); }

}  // namespace

Kinematics::Kinematics(const ApolloModel& model) : model_(validated(model)) {
  const KDL::Chain arm_chain = apollo_arm_chain(model_), full_chain = apollo_full_chain(model_);
  // The chain is KDL's; its fixed placements (a segment's pose at joint angle
  // 0: KDL applies the joint rotation first, about the placement's z axis)
  // are read back once for the fixed-size recursions below.
  for (int i = 0; i < kNumJoints; ++i) {
    const KDL::Frame f = full_chain.getSegment(static_cast<unsigned int>(i)).pose(0.0);
    joint_placement_[static_cast<std::size_t>(i)] = Placement{rotation_of(f), to_eigen(f.p)};
  }
  const KDL::Frame to_wrist = arm_chain.getSegment(kNumActiveJoints).pose(0.0);
  wrist_placement_ = Placement{rotation_of(to_wrist), to_eigen(to_wrist.p)};
  const KDL::Frame to_tip = full_chain.getSegment(kNumJoints).pose(0.0);
  tip_placement_ = Placement{rotation_of(to_tip), to_eigen(to_tip.p)};
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const LinkInertia& link = model_.links[static_cast<std::size_t>(i)];
    bodies_[static_cast<std::size_t>(i)] = Body{i, link.mass_kg, link.center_of_mass_m, link.inertia_about_com_kg_m2};
  }
  // The passive wrist and the probe: a point mass at W, carried by link 3 (the
  // passive wrist passes only a force to the arm).
  bodies_[kNumActiveJoints] =
      Body{kNumActiveJoints - 1, model_.passive_mass_kg(), wrist_placement_.p, Eigen::Matrix3d::Zero()};
  // The whole chain's rigid bodies, each on its joint (the probe on joint 6).
  for (int i = 0; i < kNumJoints; ++i) {
    const LinkInertia& link =
        i < kNumActiveJoints ? model_.links[static_cast<std::size_t>(i)]
                             : model_.wrist_links[static_cast<std::size_t>(i - kNumActiveJoints)];
    chain_bodies_[static_cast<std::size_t>(i)] = Body{i, link.mass_kg, link.center_of_mass_m, link.inertia_about_com_kg_m2};
  }
  chain_bodies_[kNumJoints] = Body{kNumJoints - 1, model_.probe.mass_kg, model_.probe.center_of_mass_m,
                                   model_.probe.inertia_about_com_kg_m2};
  for (std::size_t i = 0; i < R_.size(); ++i) {
    R_[i].setIdentity();
    o_[i].setZero();
  }
  for (std::size_t b = 0; b < O_com_.size(); ++b) {
    O_com_[b].setZero();
    O_inertia_[b].setZero();
  }
}

namespace {

// Frame i = frame (i-1) * placement * Rz(q): R = R_prev P.R Rz(q), o = o_prev + R_prev P.p.
inline void next_frame(const Eigen::Matrix3d& R_prev, const Eigen::Vector3d& o_prev, const Eigen::Matrix3d& P_R,
                       const Eigen::Vector3d& P_p, double q, Eigen::Matrix3d& R, Eigen::Vector3d& o) noexcept {
  const Eigen::Matrix3d A = R_prev * P_R;
  const double c = std::cos(q), s = std::sin(q);
  R.col(0) = c * A.col(0) + s * A.col(1);
  R.col(1) = c * A.col(1) - s * A.col(0);
  R.col(2) = A.col(2);
  o = o_prev + R_prev * P_p;
}

}  // namespace

void Kinematics::arm_frames(const Eigen::Vector3d& q_active) noexcept {
  const Placement& p0 = joint_placement_[0];
  // Frame 1 from the base (identity, origin 0).
  const double c = std::cos(q_active(0)), s = std::sin(q_active(0));
  R_[0].col(0) = c * p0.R.col(0) + s * p0.R.col(1);
  R_[0].col(1) = c * p0.R.col(1) - s * p0.R.col(0);
  R_[0].col(2) = p0.R.col(2);
  o_[0] = p0.p;
  for (int i = 1; i < kNumActiveJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    next_frame(R_[k - 1], o_[k - 1], joint_placement_[k].R, joint_placement_[k].p, q_active(i), R_[k], o_[k]);
  }
  R_wrist_ = R_[2] * wrist_placement_.R;
  O_W_ = o_[2] + R_[2] * wrist_placement_.p;
}

void Kinematics::full_frames(const Vector6d& q, int last_frame) noexcept {
  arm_frames(q.head<3>());
  for (int i = kNumActiveJoints; i < last_frame; ++i) {
    const auto k = static_cast<std::size_t>(i);
    next_frame(R_[k - 1], o_[k - 1], joint_placement_[k].R, joint_placement_[k].p, q(i), R_[k], o_[k]);
  }
}

void Kinematics::body_state() noexcept {
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const Body& body = bodies_[b];
    const auto j = static_cast<std::size_t>(body.joint);
    O_com_[b] = o_[j] + R_[j] * body.com;
    O_inertia_[b] = R_[j] * body.inertia_about_com * R_[j].transpose();
  }
}

Eigen::Matrix3d Kinematics::jacobian_at_wrist() const noexcept {
  Eigen::Matrix3d J;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    J.col(i) = R_[k].col(2).cross(O_W_ - o_[k]);
  }
  return J;
}

Eigen::Matrix3d Kinematics::composite_mass_matrix() const noexcept {
  // M = sum over bodies of m Jv^T Jv + Jw^T I Jw (Jv, Jw: the body's COM Jacobians).
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const Body& body = bodies_[b];
    Eigen::Matrix3d Jv = Eigen::Matrix3d::Zero(), Jw = Eigen::Matrix3d::Zero();
    for (int i = 0; i <= body.joint; ++i) {
      const auto k = static_cast<std::size_t>(i);
      Jw.col(i) = R_[k].col(2);
      Jv.col(i) = Jw.col(i).cross(O_com_[b] - o_[k]);
    }
    M.noalias() += body.mass_kg * (Jv.transpose() * Jv);
    M.noalias() += Jw.transpose() * O_inertia_[b] * Jw;
  }
  return 0.5 * (M + M.transpose());
}

Eigen::Vector3d Kinematics::newton_euler(const Eigen::Vector3d& qd, const Eigen::Vector3d& base_acceleration) const
    noexcept {
  // Forward: angular velocity w, angular acceleration al and the linear
  // acceleration a of each joint origin (zero joint accelerations).
  std::array<Eigen::Vector3d, kNumActiveJoints> w, al, a;
  Eigen::Vector3d w_prev = Eigen::Vector3d::Zero(), al_prev = Eigen::Vector3d::Zero(), a_prev = base_acceleration;
  Eigen::Vector3d o_prev = Eigen::Vector3d::Zero();
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Eigen::Vector3d r = o_[k] - o_prev;
    a[k] = a_prev + al_prev.cross(r) + w_prev.cross(w_prev.cross(r));
    const Eigen::Vector3d w_rel = qd(i) * R_[k].col(2);
    w[k] = w_prev + w_rel;
    al[k] = al_prev + w_prev.cross(w_rel);
    w_prev = w[k];
    al_prev = al[k];
    a_prev = a[k];
    o_prev = o_[k];
  }
  // Backward: force f and moment n (about the joint origin) each link passes to its parent.
  Eigen::Vector3d tau, f = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
  for (int i = kNumActiveJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    if (i + 1 < kNumActiveJoints) n += (o_[k + 1] - o_[k]).cross(f);
    for (std::size_t b = 0; b < bodies_.size(); ++b) {
      if (bodies_[b].joint != i) continue;
      const Eigen::Vector3d r = O_com_[b] - o_[k];
      const Eigen::Vector3d F = bodies_[b].mass_kg * (a[k] + al[k].cross(r) + w[k].cross(w[k].cross(r)));
      const Eigen::Vector3d N = O_inertia_[b] * al[k] + w[k].cross(O_inertia_[b] * w[k]);
      f += F;
      n += N + r.cross(F);
    }
    tau(i) = R_[k].col(2).dot(n);
  }
  return tau;
}

Eigen::Vector3d Kinematics::wrist_position(const Eigen::Vector3d& q_active) {
  arm_frames(q_active);
  return O_W_;
}

Eigen::Matrix3d Kinematics::wrist_base_rotation(const Eigen::Vector3d& q_active) {
  arm_frames(q_active);
  return R_wrist_;
}

Eigen::Vector3d Kinematics::tip_position(const Vector6d& q) {
  full_frames(q, kNumJoints);
  return o_[kNumJoints - 1] + R_[kNumJoints - 1] * tip_placement_.p;
}

Eigen::Vector3d Kinematics::probe_axis(const Vector6d& q) {
  // W (frames 4-6 share it) and T from one pass.
  full_frames(q, kNumJoints);
  const Eigen::Vector3d O_T = o_[kNumJoints - 1] + R_[kNumJoints - 1] * tip_placement_.p;
  return (O_T - O_W_).normalized();
}

Eigen::Isometry3d Kinematics::frame_in_base(const Vector6d& q, int frame_index) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  if (frame_index <= 0 || frame_index > kNumJoints + 1) return pose;
  full_frames(q, std::min(frame_index, kNumJoints));
  const auto k = static_cast<std::size_t>(std::min(frame_index, kNumJoints) - 1);
  pose.linear() = R_[k];
  pose.translation() = o_[k];
  if (frame_index == kNumJoints + 1) {
    pose.translation() = o_[k] + R_[k] * tip_placement_.p;
    pose.linear() = R_[k] * tip_placement_.R;
  }
  return pose;
}

Eigen::Matrix3d Kinematics::wrist_jacobian(const Eigen::Vector3d& q_active) {
  arm_frames(q_active);
  return jacobian_at_wrist();
}

double Kinematics::condition_number(const Eigen::Matrix3d& matrix) { return linalg::condition_number(matrix); }

Eigen::Vector3d Kinematics::gravity_from_frames() const noexcept {
  // tau_j = z_j . ((S_j - M_j o_j) x (-g)): M_j and S_j the mass and first
  // moment of everything joint j carries (Newton-Euler at rest, in closed form).
  const Eigen::Vector3d minus_g = -model_.gravity_in_base_m_s2;
  Eigen::Vector3d tau;
  double mass = 0.0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (int i = kNumActiveJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    for (std::size_t b = 0; b < bodies_.size(); ++b) {
      if (bodies_[b].joint != i) continue;
      const Eigen::Vector3d com = o_[k] + R_[k] * bodies_[b].com;
      mass += bodies_[b].mass_kg;
      moment += bodies_[b].mass_kg * com;
    }
    tau(i) = R_[k].col(2).dot((moment - mass * o_[k]).cross(minus_g));
  }
  return tau;
}

Eigen::Vector3d Kinematics::gravity_torque(const Eigen::Vector3d& q_active) {
  arm_frames(q_active);
  return gravity_from_frames();
}

void Kinematics::kinematics(const Vector6d& q, ArmKinematics& out) noexcept {
  full_frames(q, kNumJoints);  // frames 1-3 and W first, then 4-6
  out.O_W = O_W_;
  out.O_T = o_[kNumJoints - 1] + R_[kNumJoints - 1] * tip_placement_.p;
  out.wrist_jacobian = jacobian_at_wrist();
  out.gravity_torque = gravity_from_frames();
}

Eigen::Matrix3d Kinematics::mass_matrix(const Eigen::Vector3d& q_active) {
  arm_frames(q_active);
  body_state();
  return composite_mass_matrix();
}

Eigen::Vector3d Kinematics::coriolis_torque(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active) {
  arm_frames(q_active);
  body_state();
  return newton_euler(qd_active, Eigen::Vector3d::Zero());
}

void Kinematics::dynamics(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active, ArmDynamics& out) noexcept {
  arm_frames(q_active);
  body_state();
  out.mass_matrix = composite_mass_matrix();
  out.bias_torque = newton_euler(qd_active, -model_.gravity_in_base_m_s2);
  out.wrist_jacobian = jacobian_at_wrist();
  out.O_W = O_W_;
}

Vector6d Kinematics::chain_gravity_torque(const Vector6d& q) {
  full_frames(q, kNumJoints);
  // tau_j = z_j . ((S_j - M_j o_j) x (-g)): M_j, S_j the mass and first moment
  // of every body joint j carries.
  const Eigen::Vector3d minus_g = -model_.gravity_in_base_m_s2;
  Vector6d tau;
  double mass = 0.0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (int i = kNumJoints - 1; i >= 0; --i) {
    const auto k = static_cast<std::size_t>(i);
    for (const Body& body : chain_bodies_) {
      if (body.joint != i) continue;
      mass += body.mass_kg;
      moment += body.mass_kg * (o_[k] + R_[k] * body.com);
    }
    tau(i) = R_[k].col(2).dot((moment - mass * o_[k]).cross(minus_g));
  }
  return tau;
}

Matrix6d Kinematics::chain_mass_matrix(const Vector6d& q) {
  full_frames(q, kNumJoints);
  // M = sum over bodies of m Jv^T Jv + Jw^T I Jw (Jv, Jw: the body's COM Jacobians).
  Matrix6d M = Matrix6d::Zero();
  for (const Body& body : chain_bodies_) {
    const auto j = static_cast<std::size_t>(body.joint);
    const Eigen::Vector3d com = o_[j] + R_[j] * body.com;
    const Eigen::Matrix3d inertia = R_[j] * body.inertia_about_com * R_[j].transpose();
    Eigen::Matrix<double, 3, kNumJoints> Jv = Eigen::Matrix<double, 3, kNumJoints>::Zero(), Jw = Jv;
    for (int i = 0; i <= body.joint; ++i) {
      const auto k = static_cast<std::size_t>(i);
      Jw.col(i) = R_[k].col(2);
      Jv.col(i) = Jw.col(i).cross(com - o_[k]);
    }
    M.noalias() += body.mass_kg * (Jv.transpose() * Jv);
    M.noalias() += Jw.transpose() * inertia * Jw;
  }
  return 0.5 * (M + M.transpose());
}

Eigen::Vector3d Kinematics::forward_dynamics(const Eigen::Vector3d& q_active, const Eigen::Vector3d& qd_active,
                                             const Eigen::Vector3d& tau, const Eigen::Vector3d& O_force_at_W) noexcept {
  ArmDynamics d;
  dynamics(q_active, qd_active, d);
  return d.mass_matrix.llt().solve(tau + d.wrist_jacobian.transpose() * O_force_at_W - d.bias_torque);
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
