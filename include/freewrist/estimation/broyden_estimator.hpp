// Broyden update of the full 3x3 interaction matrix (paper Eq. 10-13, Algorithm 2).
//
//   if ||dW_k|| >= r_eps:  J_k = J_{k-1} + alpha (dT_k - J_{k-1} dW_k) dW_k^T / ||dW_k||^2
//   else:                  J_k = J_{k-1}
//
// A rank-one secant correction: after the update J_k dW_k moves a fraction
// alpha of the way from J_{k-1} dW_k to the measured dT_k (alpha = 1 meets the
// secant condition J_k dW_k = dT_k exactly); directions orthogonal to dW_k
// are untouched, so J converges only along the directions the motion excites.
// Paper values: alpha = 0.5, r_eps = 1e-4 m per 10 ms. On top of Algorithm 2:
// screening of the sample and the revert guard of JacobianEstimator.
#pragma once

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

class BroydenEstimator final : public JacobianEstimator {
 public:
  /// alpha in (0, 1], r_eps > 0; throws ConfigError naming the parameter.
  static constexpr double kDefaultAlpha = 0.5;
  explicit BroydenEstimator(const Eigen::Matrix3d& J0, double alpha = kDefaultAlpha, double r_eps = kDefaultREps,
                            const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "broyden"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  double alpha() const noexcept { return alpha_; }

 private:
  double alpha_;
};

}  // namespace freewrist
