#include "freewrist/estimation/alam_estimator.hpp"

#include <cmath>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

AdaptiveLeverArmEstimator::AdaptiveLeverArmEstimator(const Eigen::Matrix3d& J0, double lam, double r_eps, int window,
                                                     double axis_eps, const EstimatorLimits& limits)
    : JacobianEstimator("AdaptiveLeverArmEstimator", J0, r_eps, limits),
      lam_(lam),
      window_(window),
      axis_eps_(axis_eps) {
  require(positive_finite(lam) && lam <= 1.0, owner_, "lam", "must be in (0, 1]");
  require(window >= 1 && window <= kMaxWindow, owner_, "window", "must be in [1, 10000] samples");
  require(std::isfinite(axis_eps) && axis_eps >= 0.0, owner_, "axis_eps", "must be finite and >= 0 (metres)");
  validate_J0(J0);
  ring_.resize(static_cast<std::size_t>(window_));
}

void AdaptiveLeverArmEstimator::validate_J0(const Eigen::Matrix3d& J0) const {
  Eigen::Matrix3d off = J0;
  off.diagonal().setZero();
  require(off.isZero(0.0) && J0(1, 1) == 1.0, owner_, "J0",
          "must have the lever-arm structure diag(Jxx, 1, Jzz) of Eq. 5 (zero off-diagonal, J0[1][1] = 1)");
}

void AdaptiveLeverArmEstimator::reset_state() noexcept {
  head_ = 0;
  fill_ = 0;
}

void AdaptiveLeverArmEstimator::push(const LateralSample& sample) noexcept {
  ring_[static_cast<std::size_t>(head_)] = sample;
  head_ = (head_ + 1) % window_;
  if (fill_ < window_) ++fill_;
}

EstimatorStatus AdaptiveLeverArmEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  // Algorithm 1: ||dW_k|| < r_eps (or a bad sample) -> J_k = J_{k-1}.
  if (const auto early = screen(I_dW, I_dT)) return *early;
  const LateralSample sample{I_dW.x(), I_dW.z(), I_dT.x(), I_dT.z()};

  double Jxx_inst = 0.0, Jzz_inst = 0.0;
  bool use_x = false, use_z = false;
  if (window_ == 1) {
    // Algorithm 1 as printed: J_inst = dT_k / dW_k, element-wise, on x and z.
    use_x = std::abs(sample.dW_x) >= axis_eps_;
    use_z = std::abs(sample.dW_z) >= axis_eps_;
    if (use_x) Jxx_inst = sample.dT_x / sample.dW_x;
    if (use_z) Jzz_inst = sample.dT_z / sample.dW_z;
  } else {
    // Eq. 6 by least squares over the newest window_ usable samples: the
    // stored ones minus the oldest when the ring is full, plus this one.
    double sww_x = sample.dW_x * sample.dW_x, swt_x = sample.dW_x * sample.dT_x;
    double sww_z = sample.dW_z * sample.dW_z, swt_z = sample.dW_z * sample.dT_z;
    for (int i = 0; i < fill_; ++i) {
      if (fill_ == window_ && i == head_) continue;  // the oldest drops out
      const LateralSample& s = ring_[static_cast<std::size_t>(i)];
      sww_x += s.dW_x * s.dW_x;
      swt_x += s.dW_x * s.dT_x;
      sww_z += s.dW_z * s.dW_z;
      swt_z += s.dW_z * s.dT_z;
    }
    const double eps_sq = axis_eps_ * axis_eps_;
    use_x = sww_x >= eps_sq;
    use_z = sww_z >= eps_sq;
    if (use_x) Jxx_inst = swt_x / sww_x;
    if (use_z) Jzz_inst = swt_z / sww_z;
  }

  if (!use_x && !use_z) {
    push(sample);  // a usable sample (||dW|| >= r_eps), but with no lateral information
    return finish(EstimatorStatus::kSkipped);
  }
  // Eq. 7 on each guarded axis; y stays 1, off-diagonal stays 0.
  Eigen::Matrix3d candidate = J_;
  if (use_x) candidate(0, 0) = (1.0 - lam_) * J_(0, 0) + lam_ * Jxx_inst;
  if (use_z) candidate(2, 2) = (1.0 - lam_) * J_(2, 2) + lam_ * Jzz_inst;
  const EstimatorStatus status = commit(candidate);
  if (status == EstimatorStatus::kUpdated) push(sample);
  return status;
}

std::unique_ptr<JacobianEstimator> AdaptiveLeverArmEstimator::clone() const {
  return std::make_unique<AdaptiveLeverArmEstimator>(*this);
}

}  // namespace freewrist
