// Broyden with leakage toward a prior J (beyond the paper).
//
//   every call (time update):    J' = J_{k-1} + leak (J_prior - J_{k-1})
//   if ||dW_k|| >= r_eps:        J_k = J' + alpha (dT_k - J' dW_k) dW_k^T / ||dW_k||^2
//   else:                        J_k = J'
//
// Plain Broyden freezes when the robot stops (Eq. 13) and keeps forever
// what it learnt in directions it no longer excites; with a leak the
// estimate relaxes to the model J_prior (e.g. the lever arm of the planned
// insertion point) with the time constant tau = -period / ln(1 - leak)
// (leak = 1e-3 at 100 Hz: 10 s), while an exciting motion keeps it on the
// measurements. The price is a bias toward J_prior of order leak / alpha
// under excitation. leak = 0 is BroydenEstimator exactly. The leak is not
// applied when its result would fail the revert guard (the status then
// still describes the sample: SKIPPED or REJECTED).
#pragma once

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

class LeakyBroydenEstimator final : public JacobianEstimator {
 public:
  /// alpha in (0, 1], leak in [0, 1), r_eps > 0; J_prior validated like J0.
  static constexpr double kDefaultAlpha = 0.5;
  static constexpr double kDefaultLeak = 1e-3;
  LeakyBroydenEstimator(const Eigen::Matrix3d& J0, const Eigen::Matrix3d& J_prior, double alpha = kDefaultAlpha,
                        double leak = kDefaultLeak, double r_eps = kDefaultREps, const EstimatorLimits& limits = {});
  /// J_prior = J0.
  explicit LeakyBroydenEstimator(const Eigen::Matrix3d& J0, double alpha = kDefaultAlpha, double leak = kDefaultLeak,
                                 double r_eps = kDefaultREps, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "leaky-broyden"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  double alpha() const noexcept { return alpha_; }
  double leak() const noexcept { return leak_; }
  const Eigen::Matrix3d& J_prior() const noexcept { return J_prior_; }

 private:
  double alpha_;
  double leak_;
  Eigen::Matrix3d J_prior_;
};

}  // namespace freewrist
