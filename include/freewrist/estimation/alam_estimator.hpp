// Adaptable Lever Arm Model, ALAM (paper Eq. 5-7, Algorithm 1).
//
// J is constrained to the lever-arm structure of Eq. 5 in the insertion frame:
//   J = diag(Jxx, 1, Jzz)       (y: along the probe, which is rigid: dT_y = dW_y)
// Each usable sample (||dW_k|| >= r_eps) gives an instantaneous estimate per
// lateral axis a in {x, z}, by least squares over the last n usable samples
// (Eq. 6, v_T = J v_W on rows x and z):
//   Jaa_inst = sum_i dT_a,i dW_a,i / sum_i dW_a,i^2      (n = 1: dT_a,k / dW_a,k)
// then the exponential filter of Eq. 7:
//   Jaa_k = (1 - lambda) Jaa_{k-1} + lambda Jaa_inst.
// Per-axis guard (not in the paper): the element-wise division of Algorithm 1
// is undefined when one lateral component of dW is tiny although ||dW|| >=
// r_eps. An axis whose window has sum dW_a^2 < axis_eps^2 (n = 1: |dW_a,k| <
// axis_eps) keeps its previous value; if neither axis qualifies the status is
// kSkipped. With n = 1 and no guard triggered this is Algorithm 1 exactly;
// axis_eps = 0 disables the guard (a zero component then makes the candidate
// non-finite and the update is reverted).
//
// ALAM cannot represent coupling: an off-diagonal true J is projected onto
// its diagonal model (and the residual shows in the reconstruction error).
#pragma once

#include <vector>

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

class AdaptiveLeverArmEstimator final : public JacobianEstimator {
 public:
  /// Largest least-squares window accepted (samples).
  static constexpr int kMaxWindow = 10000;

  /// J0 must be diag(Jxx, 1, Jzz) (ConfigError otherwise); lam in (0, 1];
  /// r_eps > 0; window in [1, kMaxWindow]; axis_eps >= 0 (metres).
  static constexpr double kDefaultLambda = 0.6;
  static constexpr int kDefaultWindow = 1;
  explicit AdaptiveLeverArmEstimator(const Eigen::Matrix3d& J0, double lam = kDefaultLambda,
                                     double r_eps = kDefaultREps, int window = kDefaultWindow, double axis_eps = 1e-5, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "alam"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  double lam() const noexcept { return lam_; }
  int window() const noexcept { return window_; }
  double axis_eps() const noexcept { return axis_eps_; }
  /// Usable samples currently in the least-squares window (<= window()).
  int window_fill() const noexcept { return fill_; }

 protected:
  void reset_state() noexcept override;
  void validate_J0(const Eigen::Matrix3d& J0) const override;

 private:
  struct LateralSample {
    double dW_x, dW_z, dT_x, dT_z;
  };
  void push(const LateralSample& sample) noexcept;

  double lam_;
  int window_;
  double axis_eps_;
  std::vector<LateralSample> ring_;  // sized once: window_ entries
  int head_ = 0;                     // next slot to write (the oldest when full)
  int fill_ = 0;
};

}  // namespace freewrist
