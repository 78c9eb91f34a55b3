#include "freewrist/estimation/broyden_estimator.hpp"

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

BroydenEstimator::BroydenEstimator(const Eigen::Matrix3d& J0, double alpha, double r_eps, const EstimatorLimits& limits)
    : JacobianEstimator("BroydenEstimator", J0, r_eps, limits), alpha_(alpha) {
  require(positive_finite(alpha) && alpha <= 1.0, owner_, "alpha", "must be in (0, 1]");
}

EstimatorStatus BroydenEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  // Eq. 11-13: non-finite, glitch or ||dW|| < r_eps -> J_k = J_{k-1}. screen()
  // also leaves innovation_ = dT_k - J_{k-1} dW_k.
  if (const auto early = screen(I_dW, I_dT)) return *early;
  // Eq. 10.
  const Eigen::Matrix3d candidate = J_ + (alpha_ / I_dW.squaredNorm()) * innovation_ * I_dW.transpose();
  return commit(candidate);
}

std::unique_ptr<JacobianEstimator> BroydenEstimator::clone() const {
  return std::make_unique<BroydenEstimator>(*this);
}

}  // namespace freewrist
