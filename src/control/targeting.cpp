#include "freewrist/control/targeting.hpp"

#include <cmath>
#include <string>

#include <Eigen/LU>

#include "freewrist/config_error.hpp"
#include "freewrist/linalg.hpp"

namespace freewrist {
namespace {

void require(bool ok, const std::string& field, const char* reason) {
  if (!ok) throw ConfigError(field + ": " + reason);
}

}  // namespace

TargetingWorkspace TargetingWorkspace::around_probe(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                                    double wrist_to_apex_m, double tip_mobility_radius_m) {
  TargetingWorkspace ws;
  const Eigen::Vector3d axis = O_T - O_W;
  require(O_W.allFinite() && O_T.allFinite() && axis.norm() > 1e-6, "TargetingWorkspace.around_probe",
          "W and T must be finite and distinct");
  ws.O_axis = axis.normalized();
  ws.O_apex = O_W + wrist_to_apex_m * ws.O_axis;
  ws.O_tip_rest = O_T;
  ws.tip_mobility_radius_m = tip_mobility_radius_m;
  ws.validate();
  return ws;
}

void TargetingWorkspace::validate() const {
  require(O_apex.allFinite(), "TargetingWorkspace.O_apex", "must be finite");
  require(O_axis.allFinite() && std::abs(O_axis.norm() - 1.0) < 1e-9, "TargetingWorkspace.O_axis",
          "must be a finite unit vector");
  require(std::isfinite(half_angle_rad) && half_angle_rad > 0.0 && half_angle_rad < 1.5707963267948966,
          "TargetingWorkspace.half_angle_rad", "must be in (0, pi/2)");
  require(std::isfinite(min_depth_m) && std::isfinite(max_depth_m) && min_depth_m >= 0.0 && max_depth_m > min_depth_m,
          "TargetingWorkspace.max_depth_m", "need 0 <= min_depth_m < max_depth_m, finite");
  require(O_tip_rest.allFinite(), "TargetingWorkspace.O_tip_rest", "must be finite");
  require(std::isfinite(tip_mobility_radius_m), "TargetingWorkspace.tip_mobility_radius_m", "must be finite");
}

WorkspaceCheck TargetingWorkspace::check(const Eigen::Vector3d& O_T_target) const noexcept {
  if (!O_T_target.allFinite()) return WorkspaceCheck::kNonFinite;
  const Eigen::Vector3d from_apex = O_T_target - O_apex;
  const double depth = from_apex.dot(O_axis);
  if (depth < min_depth_m || depth > max_depth_m) return WorkspaceCheck::kOutsideDepth;
  const double lateral = (from_apex - depth * O_axis).norm();
  if (lateral > std::tan(half_angle_rad) * depth) return WorkspaceCheck::kOutsideCone;
  if (tip_mobility_radius_m > 0.0 && (O_T_target - O_tip_rest).norm() > tip_mobility_radius_m)
    return WorkspaceCheck::kOutsideTipMobility;
  return WorkspaceCheck::kInside;
}

bool RigidProbeModel::set(const Eigen::Vector3d& W0, const Eigen::Vector3d& T0, const Eigen::Matrix3d& O_J) noexcept {
  const Eigen::Vector3d axis = T0 - W0;
  const double length = axis.norm();
  if (!W0.allFinite() || !T0.allFinite() || !O_J.allFinite() || !(length > 1e-6) || !std::isfinite(length))
    return false;
  O_W0 = W0;
  O_u0 = axis / length;
  length_m = length;
  G = (Eigen::Matrix3d::Identity() - O_u0 * O_u0.transpose()) * (O_J - Eigen::Matrix3d::Identity()) / length;
  return true;
}

Eigen::Vector3d RigidProbeModel::tip(const Eigen::Vector3d& dW) const noexcept {
  const Eigen::Vector3d v = O_u0 + G * dW;
  return O_W0 + dW + length_m * v / v.norm();
}

Eigen::Matrix3d RigidProbeModel::jacobian(const Eigen::Vector3d& dW) const noexcept {
  const Eigen::Vector3d v = O_u0 + G * dW;
  const double norm = v.norm();
  const Eigen::Vector3d n = v / norm;
  return Eigen::Matrix3d::Identity() + (length_m / norm) * (Eigen::Matrix3d::Identity() - n * n.transpose()) * G;
}

bool RigidProbeModel::solve(const Eigen::Vector3d& O_T_target, const Eigen::Vector3d& O_dW_initial,
                            Eigen::Vector3d& O_dW_out, double tolerance_m, int max_iterations) const noexcept {
  if (!O_T_target.allFinite() || !O_dW_initial.allFinite()) return false;
  Eigen::Vector3d dW = O_dW_initial;
  for (int i = 0; i <= max_iterations; ++i) {
    // |u_0 + G dW| near 0: the model has no direction there.
    if ((O_u0 + G * dW).norm() < 1e-6) return false;
    const Eigen::Vector3d residual = tip(dW) - O_T_target;
    if (!residual.allFinite()) return false;
    if (residual.norm() <= tolerance_m) {
      O_dW_out = dW;
      return true;
    }
    if (i == max_iterations) break;
    const Eigen::Matrix3d Jm = jacobian(dW);
    const double det = Jm.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) return false;
    // Newton's step, halved while it does not reduce the residual (far from
    // the solution the normalisation bends the path).
    const Eigen::Vector3d step = Jm.inverse() * residual;
    double scale = 1.0;
    for (int halving = 0; halving < 30; ++halving, scale *= 0.5) {
      const Eigen::Vector3d candidate = dW - scale * step;
      if ((O_u0 + G * candidate).norm() >= 1e-6 && (tip(candidate) - O_T_target).norm() < residual.norm()) break;
    }
    dW -= scale * step;
  }
  return false;
}

void IdentificationConfig::validate(const char* owner) const {
  const std::string o(owner);
  require(std::isfinite(amplitude_m) && amplitude_m > 0.0 && amplitude_m <= kMaxAmplitudeM, o + ".amplitude_m",
          "must be in (0, 0.002] m");
  require(std::isfinite(max_speed_m_s) && max_speed_m_s > 0.0 && max_speed_m_s <= 0.1, o + ".max_speed_m_s",
          "must be in (0, 0.1] m/s");
  require(cycles >= 1 && cycles <= 20, o + ".cycles", "must be in [1, 20]");
}

void TargetingConfig::validate(const char* owner) const {
  const std::string o(owner);
  closed_loop.validate((o + ".closed_loop").c_str());
  tip_setpoint.validate((o + ".tip_setpoint").c_str());
  require(std::isfinite(dwell_s) && dwell_s >= 0.0 && dwell_s <= 5.0, o + ".dwell_s", "must be in [0, 5] s");
  require(std::isfinite(max_wrist_step_m) && max_wrist_step_m > 0.0 && max_wrist_step_m <= 0.2,
          o + ".max_wrist_step_m", "must be in (0, 0.2] m");
  require(std::isfinite(max_wrist_travel_m) && max_wrist_travel_m > 0.0 && max_wrist_travel_m <= 0.2,
          o + ".max_wrist_travel_m", "must be in (0, 0.2] m");
  require(open_loop_model == OpenLoopModel::kLinear || open_loop_model == OpenLoopModel::kRigidProbe,
          o + ".open_loop_model", "must be linear or rigid_probe");
  identification.validate((o + ".identification").c_str());
  require(std::isfinite(min_singular_value) && min_singular_value > 0.0 && min_singular_value < 1.0,
          o + ".min_singular_value", "must be in (0, 1)");
  require(std::isfinite(closed_loop_singular_value_ratio) && closed_loop_singular_value_ratio > 0.0 &&
              closed_loop_singular_value_ratio <= 1.0,
          o + ".closed_loop_singular_value_ratio", "must be in (0, 1]");
  require(estimator_decimation >= 1 && estimator_decimation <= 1000, o + ".estimator_decimation",
          "must be in [1, 1000] ticks");
  require(estimator_stale_periods >= 1, o + ".estimator_stale_periods", "must be >= 1");
  require(fallback_J.allFinite(), o + ".fallback_J", "must be finite");
  require(linalg::singular_values(fallback_J)(2) >= min_singular_value, o + ".fallback_J",
          "must be invertible safely (smallest singular value >= min_singular_value)");
}

}  // namespace freewrist
