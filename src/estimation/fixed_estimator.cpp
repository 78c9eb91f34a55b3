#include "freewrist/estimation/fixed_estimator.hpp"

namespace freewrist {

FixedEstimator::FixedEstimator(const Eigen::Matrix3d& J0, double r_eps, const EstimatorLimits& limits)
    : JacobianEstimator("FixedEstimator", J0, r_eps, limits) {}

EstimatorStatus FixedEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  if (const auto early = screen(I_dW, I_dT)) return *early;
  return finish(EstimatorStatus::kUpdated);
}

std::unique_ptr<JacobianEstimator> FixedEstimator::clone() const { return std::make_unique<FixedEstimator>(*this); }

}  // namespace freewrist
