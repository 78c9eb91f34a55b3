#include "freewrist/estimation/fulcrum_estimator.hpp"

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kQuarterPi = 0.78539816339744830962;
}  // namespace

FulcrumEstimator::FulcrumEstimator(const Eigen::Matrix3d& J0, int window, double r_eps, double min_spread_rad,
                                   double probe_length_m, const EstimatorLimits& limits)
    : JacobianEstimator("FulcrumEstimator", J0, r_eps, limits),
      window_(window),
      min_spread_rad_(min_spread_rad),
      min_spread_sin_sq_(std::sin(min_spread_rad) * std::sin(min_spread_rad)),
      probe_length_m_(probe_length_m),
      pivot_(Eigen::Vector3d::Constant(kNaN)) {
  require(window >= 2 && window <= kMaxWindow, owner_, "window", "must be in [2, 10000] samples (lines)");
  require(positive_finite(min_spread_rad) && min_spread_rad <= kQuarterPi, owner_, "min_spread_rad",
          "must be in (0, pi/4]");
  require(positive_finite(probe_length_m) && probe_length_m >= kMinProbeLengthM, owner_, "probe_length_m",
          "must be finite and >= 1e-3 m");
  ring_.resize(static_cast<std::size_t>(window_));
}

void FulcrumEstimator::reset_state() noexcept {
  head_ = 0;
  fill_ = 0;
  pivot_.setConstant(kNaN);
  has_pivot_ = false;
  spread_rad_ = 0.0;
}

Eigen::Matrix3d FulcrumEstimator::lever_arm_jacobian(const Eigen::Vector3d& W, const Eigen::Vector3d& T,
                                                     const Eigen::Vector3d& pivot) noexcept {
  const Eigen::Vector3d axis = T - W;
  const double L = axis.norm();
  if (!(L > 0.0) || !std::isfinite(L)) return Eigen::Matrix3d::Constant(kNaN);
  const Eigen::Vector3d u = axis / L;
  const double d = u.dot(pivot - W);
  const Eigen::Matrix3d uu = u * u.transpose();
  return uu + (1.0 - L / d) * (Eigen::Matrix3d::Identity() - uu);
}

void FulcrumEstimator::push_line(const Eigen::Vector3d& W, const Eigen::Vector3d& T) noexcept {
  Line& line = ring_[static_cast<std::size_t>(head_)];
  line.point = W;
  line.direction = (T - W).normalized();
  head_ = (head_ + 1) % window_;
  if (fill_ < window_) ++fill_;
}

EstimatorStatus FulcrumEstimator::prime(const Eigen::Vector3d& W, const Eigen::Vector3d& T) noexcept {
  sample_W_ = W;
  sample_T_ = T;
  has_sample_ = true;
  push_line(W, T);
  return EstimatorStatus::kPrimed;
}

EstimatorStatus FulcrumEstimator::update_absolute(const Eigen::Vector3d& I_W, const Eigen::Vector3d& I_T) noexcept {
  if (!I_W.allFinite() || !I_T.allFinite() || !((I_T - I_W).norm() >= kMinProbeLengthM))
    return finish(EstimatorStatus::kRejected);
  if (!has_sample_) return finish(prime(I_W, I_T));
  const Eigen::Vector3d dW = I_W - sample_W_;
  const Eigen::Vector3d dT = I_T - sample_T_;
  sample_W_ = I_W;  // a finite sample is always the new reference (see the interface)
  sample_T_ = I_T;
  return measure(I_W, I_T, dW, dT);
}

EstimatorStatus FulcrumEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  if (!has_sample_) prime(Eigen::Vector3d::Zero(), Eigen::Vector3d(0.0, probe_length_m_, 0.0));
  if (!I_dW.allFinite() || !I_dT.allFinite()) return finish(EstimatorStatus::kRejected);
  const Eigen::Vector3d W = sample_W_ + I_dW;
  const Eigen::Vector3d T = sample_T_ + I_dT;
  if (!W.allFinite() || !T.allFinite() || !((T - W).norm() >= kMinProbeLengthM))
    return finish(EstimatorStatus::kRejected);
  const EstimatorStatus status = measure(W, T, I_dW, I_dT);
  if (status != EstimatorStatus::kRejected) {  // a glitch does not move the integrated pose
    sample_W_ = W;
    sample_T_ = T;
  }
  return status;
}

EstimatorStatus FulcrumEstimator::measure(const Eigen::Vector3d& W, const Eigen::Vector3d& T,
                                          const Eigen::Vector3d& dW, const Eigen::Vector3d& dT) noexcept {
  if (const auto early = screen(dW, dT)) return *early;
  push_line(W, T);

  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int i = 0; i < fill_; ++i) {
    const Line& line = ring_[static_cast<std::size_t>(i)];
    const Eigen::Matrix3d projector = Eigen::Matrix3d::Identity() - line.direction * line.direction.transpose();
    A += projector;
    b += projector * line.point;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen;
  eigen.computeDirect(A, Eigen::EigenvaluesOnly);
  const double lambda_min = eigen.eigenvalues()(0);
  const double mean_sin_sq = lambda_min / fill_;
  spread_rad_ = std::asin(std::sqrt(std::min(1.0, std::max(0.0, mean_sin_sq))));
  if (!(mean_sin_sq >= min_spread_sin_sq_)) return finish(EstimatorStatus::kSkipped);

  const Eigen::LLT<Eigen::Matrix3d> llt(A);
  if (llt.info() != Eigen::Success) return finish(EstimatorStatus::kSkipped);
  const Eigen::Vector3d pivot = llt.solve(b);
  const double d = (T - W).normalized().dot(pivot - W);
  if (!(d > 0.0) || !pivot.allFinite()) return finish(EstimatorStatus::kReverted);  // not in front of W
  const EstimatorStatus status = commit(lever_arm_jacobian(W, T, pivot));
  if (status == EstimatorStatus::kUpdated) {
    pivot_ = pivot;
    has_pivot_ = true;
  }
  return status;
}

std::unique_ptr<JacobianEstimator> FulcrumEstimator::clone() const { return std::make_unique<FulcrumEstimator>(*this); }

}  // namespace freewrist
