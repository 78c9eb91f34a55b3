#include "freewrist/estimation/rls_estimator.hpp"

#include <cmath>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

RlsEstimator::RlsEstimator(const Eigen::Matrix3d& J0, double forgetting, double p0, double r_eps, double max_trace,
                           const EstimatorLimits& limits)
    : JacobianEstimator("RlsEstimator", J0, r_eps, limits),
      forgetting_(forgetting),
      p0_(p0),
      max_trace_(max_trace > 0.0 ? max_trace : 3.0 * p0) {
  require(positive_finite(forgetting) && forgetting <= 1.0, owner_, "forgetting", "must be in (0, 1]");
  require(positive_finite(p0) && p0 <= 1e12, owner_, "p0", "must be in (0, 1e12] (1/m^2)");
  require(std::isfinite(max_trace) && max_trace_ >= 3.0 * p0, owner_, "max_trace",
          "must be finite and >= 3 p0 (or <= 0 for the default 3 p0)");
  reset_state();
}

void RlsEstimator::reset_state() noexcept { P_ = p0_ * Eigen::Matrix3d::Identity(); }

EstimatorStatus RlsEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  if (const auto early = screen(I_dW, I_dT)) return *early;  // innovation_ = dT - J dW
  const Eigen::Vector3d Pw = P_ * I_dW;
  const double denominator = forgetting_ + I_dW.dot(Pw);
  const Eigen::Vector3d gain = Pw / denominator;
  const Eigen::Matrix3d candidate = J_ + innovation_ * gain.transpose();
  Eigen::Matrix3d P = (P_ - gain * Pw.transpose()) / forgetting_;
  P = 0.5 * (P + P.transpose()).eval();
  const double trace = P.trace();
  if (trace > max_trace_) P *= max_trace_ / trace;
  if (!P.allFinite() || !(P.trace() > 0.0)) return finish(EstimatorStatus::kReverted);
  const EstimatorStatus status = commit(candidate);
  if (status == EstimatorStatus::kUpdated) P_ = P;
  return status;
}

std::unique_ptr<JacobianEstimator> RlsEstimator::clone() const { return std::make_unique<RlsEstimator>(*this); }

}  // namespace freewrist
