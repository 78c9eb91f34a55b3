#include "freewrist/sim/environment.hpp"

#include <Eigen/Eigenvalues>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

Eigen::Vector3d unit_axis(const Eigen::Vector3d& axis, const char* field) {
  if (!axis.allFinite() || axis.norm() < 1e-9)
    throw ConfigError(std::string(field) + ": the probe axis must be finite and non-zero");
  return axis.normalized();
}

}  // namespace

const char* to_string(EnvironmentStatus status) {
  switch (status) {
    case EnvironmentStatus::kOk: return "ok";
    case EnvironmentStatus::kNotConverged: return "not_converged";
    case EnvironmentStatus::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

FreeSpaceEnvironment::FreeSpaceEnvironment(const Eigen::Vector3d& O_probe_axis)
    : O_axis_(unit_axis(O_probe_axis, "FreeSpaceEnvironment.probe_axis")) {}

EnvironmentStatus FreeSpaceEnvironment::evaluate(double, const Eigen::Vector3d& O_W, const Eigen::Vector3d&,
                                                 EnvironmentSample& out) noexcept {
  if (!O_W.allFinite()) return EnvironmentStatus::kInvalidInput;
  out.O_probe_axis = O_axis_;
  out.O_force_on_wrist_n.setZero();
  return EnvironmentStatus::kOk;
}

WristSpringEnvironment::WristSpringEnvironment(const Eigen::Vector3d& O_probe_axis, const Eigen::Vector3d& O_rest_point,
                                               const Eigen::Matrix3d& stiffness_n_m)
    : O_axis_(unit_axis(O_probe_axis, "WristSpringEnvironment.probe_axis")),
      O_rest_(O_rest_point),
      stiffness_(stiffness_n_m) {
  if (!O_rest_.allFinite()) throw ConfigError("WristSpringEnvironment.rest_point: must be finite");
  if (!stiffness_.allFinite()) throw ConfigError("WristSpringEnvironment.stiffness: must be finite");
  if ((stiffness_ - stiffness_.transpose()).cwiseAbs().maxCoeff() > 1e-9)
    throw ConfigError("WristSpringEnvironment.stiffness: must be symmetric");
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(stiffness_, Eigen::EigenvaluesOnly);
  if (eig.eigenvalues().minCoeff() < 0.0)
    throw ConfigError("WristSpringEnvironment.stiffness: must be positive semi-definite");
}

EnvironmentStatus WristSpringEnvironment::evaluate(double, const Eigen::Vector3d& O_W, const Eigen::Vector3d&,
                                                   EnvironmentSample& out) noexcept {
  if (!O_W.allFinite()) return EnvironmentStatus::kInvalidInput;
  out.O_probe_axis = O_axis_;
  out.O_force_on_wrist_n = stiffness_ * (O_rest_ - O_W);
  return EnvironmentStatus::kOk;
}

}  // namespace freewrist
