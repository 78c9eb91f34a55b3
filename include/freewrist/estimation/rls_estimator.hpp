// Recursive least squares on the full 3x3 J, with exponential forgetting
// (beyond the paper). Each row of J is regressed on the same dW, so one 3x3
// matrix P (units 1/m^2) serves the three rows:
//
//   if ||dW_k|| >= r_eps:
//     g   = P dW_k / (mu + dW_k^T P dW_k)          gain, mu = forgetting factor
//     J_k = J_{k-1} + (dT_k - J_{k-1} dW_k) g^T
//     P   = (P - g (P dW_k)^T) / mu,  then symmetrised
//     if trace(P) > max_trace: P *= max_trace / trace(P)     (anti-windup)
//
// It minimises sum_i mu^(k-i) ||dT_i - J dW_i||^2 plus a prior ||J - J0||^2 /
// p0 that fades with mu. The effective memory is 1 / (1 - mu) samples (mu =
// 0.99: 100 samples, 1 s at 100 Hz). Without excitation in some direction the
// forgetting would make P grow without bound (windup); the trace limit
// (default trace(P0) = 3 p0) caps it, and samples below r_eps are skipped
// entirely (no forgetting while the robot stands still).
// p0 sets how much the first samples move J: dW^T P0 dW = 1 for a 1 mm step
// at the default p0 = 1e6 / m^2, i.e. the first step halves the error along dW.
#pragma once

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

class RlsEstimator final : public JacobianEstimator {
 public:
  /// forgetting in (0, 1]; p0 > 0 (1/m^2); max_trace >= 3 p0, or <= 0 for the
  /// default 3 p0; r_eps > 0. ConfigError names the parameter.
  static constexpr double kDefaultForgetting = 0.99;
  static constexpr double kDefaultP0 = 1e6;
  explicit RlsEstimator(const Eigen::Matrix3d& J0, double forgetting = kDefaultForgetting, double p0 = kDefaultP0,
                        double r_eps = kDefaultREps,
                        double max_trace = 0.0, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "rls"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  double forgetting() const noexcept { return forgetting_; }
  double p0() const noexcept { return p0_; }
  double max_trace() const noexcept { return max_trace_; }
  /// The regressor covariance P (1/m^2), shared by the three rows of J.
  const Eigen::Matrix3d& covariance() const noexcept { return P_; }

 protected:
  void reset_state() noexcept override;

 private:
  double forgetting_;
  double p0_;
  double max_trace_;
  Eigen::Matrix3d P_;
};

}  // namespace freewrist
