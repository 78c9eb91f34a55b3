#include "freewrist/kinematics/insertion_frame.hpp"

#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "freewrist/config_error.hpp"

namespace freewrist {
namespace {

/// Throws ConfigError("<owner>.<field>: <reason>") unless ok (configuration time only).
void require(bool ok, const char* owner, const char* field, const char* reason) {
  if (!ok) throw ConfigError(std::string(owner) + "." + field + ": " + reason);
}

}  // namespace

InsertionFrame InsertionFrame::from_probe_axis(const Eigen::Vector3d& O_axis, const Eigen::Vector3d& O_up,
                                               const Eigen::Vector3d& O_origin) {
  require(O_axis.allFinite() && O_axis.norm() > 0.0, "InsertionFrame", "axis", "must be finite and non-zero");
  require(O_up.allFinite() && O_up.norm() > 0.0, "InsertionFrame", "up", "must be finite and non-zero");
  require(O_origin.allFinite(), "InsertionFrame", "origin", "must be finite");
  InsertionFrame frame;
  const Eigen::Vector3d y = O_axis.normalized();
  Eigen::Vector3d up = O_up.normalized();
  if (up.cross(y).norm() < kUpParallelSin) {
    // The axis is (nearly) vertical: take the base axis least aligned with it.
    Eigen::Index least = 0;
    y.cwiseAbs().minCoeff(&least);
    up = Eigen::Vector3d::Unit(least);
    frame.used_fallback_ = true;
  }
  const Eigen::Vector3d z = (up - up.dot(y) * y).normalized();
  const Eigen::Vector3d x = y.cross(z);
  frame.R_IO_.row(0) = x.transpose();
  frame.R_IO_.row(1) = y.transpose();
  frame.R_IO_.row(2) = z.transpose();
  frame.O_origin_ = O_origin;
  return frame;
}

InsertionFrame InsertionFrame::from_points(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                           const Eigen::Vector3d& O_up) {
  require(O_W.allFinite(), "InsertionFrame", "W", "must be finite");
  require(O_T.allFinite(), "InsertionFrame", "T", "must be finite");
  return from_probe_axis(O_T - O_W, O_up, O_W);
}

}  // namespace freewrist
