#include "freewrist/estimation/leaky_broyden_estimator.hpp"

#include <cmath>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

LeakyBroydenEstimator::LeakyBroydenEstimator(const Eigen::Matrix3d& J0, const Eigen::Matrix3d& J_prior, double alpha,
                                             double leak, double r_eps, const EstimatorLimits& limits)
    : JacobianEstimator("LeakyBroydenEstimator", J0, r_eps, limits), alpha_(alpha), leak_(leak), J_prior_(J_prior) {
  require(positive_finite(alpha) && alpha <= 1.0, owner_, "alpha", "must be in (0, 1]");
  require(std::isfinite(leak) && leak >= 0.0 && leak < 1.0, owner_, "leak", "must be in [0, 1)");
  require(J_prior.allFinite() && acceptable(J_prior), owner_, "J_prior",
          "must be finite, non-singular and within limits (max_condition, max_norm)");
}

LeakyBroydenEstimator::LeakyBroydenEstimator(const Eigen::Matrix3d& J0, double alpha, double leak, double r_eps,
                                             const EstimatorLimits& limits)
    : LeakyBroydenEstimator(J0, J0, alpha, leak, r_eps, limits) {}

EstimatorStatus LeakyBroydenEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  // Time update: relax toward the prior (no sample needed).
  Eigen::Matrix3d leaked = J_ + leak_ * (J_prior_ - J_);
  if (!acceptable(leaked)) leaked = J_;
  // Screening uses J_{k-1}: the recorded innovation is what a controller had.
  if (const auto early = screen(I_dW, I_dT)) {
    J_ = leaked;
    return *early;
  }
  // Measurement update: Broyden (Eq. 10) on the leaked estimate.
  const Eigen::Vector3d innovation = I_dT - leaked * I_dW;
  const Eigen::Matrix3d candidate = leaked + (alpha_ / I_dW.squaredNorm()) * innovation * I_dW.transpose();
  return commit(candidate);
}

std::unique_ptr<JacobianEstimator> LeakyBroydenEstimator::clone() const {
  return std::make_unique<LeakyBroydenEstimator>(*this);
}

}  // namespace freewrist
