#include "freewrist/control/targeting.hpp"

#include <cmath>
#include <string>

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

void TargetingConfig::validate(const char* owner) const {
  const std::string o(owner);
  closed_loop.validate((o + ".closed_loop").c_str());
  tip_setpoint.validate((o + ".tip_setpoint").c_str());
  require(std::isfinite(dwell_s) && dwell_s >= 0.0 && dwell_s <= 5.0, o + ".dwell_s", "must be in [0, 5] s");
  require(std::isfinite(max_wrist_step_m) && max_wrist_step_m > 0.0 && max_wrist_step_m <= 0.2,
          o + ".max_wrist_step_m", "must be in (0, 0.2] m");
  require(std::isfinite(min_singular_value) && min_singular_value > 0.0 && min_singular_value < 1.0,
          o + ".min_singular_value", "must be in (0, 1)");
  require(estimator_decimation >= 1 && estimator_decimation <= 1000, o + ".estimator_decimation",
          "must be in [1, 1000] ticks");
  require(estimator_stale_periods >= 1, o + ".estimator_stale_periods", "must be >= 1");
  require(fallback_J.allFinite(), o + ".fallback_J", "must be finite");
  require(linalg::singular_values(fallback_J)(2) >= min_singular_value, o + ".fallback_J",
          "must be invertible safely (smallest singular value >= min_singular_value)");
}

}  // namespace freewrist
