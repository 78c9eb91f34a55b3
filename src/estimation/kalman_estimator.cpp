#include "freewrist/estimation/kalman_estimator.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

KalmanEstimator::KalmanEstimator(const Eigen::Matrix3d& J0, double process_noise, double measurement_noise, double p0,
                                 double r_eps, const EstimatorLimits& limits)
    : JacobianEstimator("KalmanEstimator", J0, r_eps, limits), q_(process_noise), r_(measurement_noise), p0_(p0) {
  require(std::isfinite(process_noise) && process_noise >= 0.0, owner_, "process_noise",
          "must be finite and >= 0 (variance of each entry of J per update)");
  require(positive_finite(measurement_noise), owner_, "measurement_noise", "must be finite and > 0 (m^2)");
  require(positive_finite(p0), owner_, "p0", "must be finite and > 0");
  reset_state();
}

void KalmanEstimator::reset_state() noexcept { P_ = p0_ * Matrix9d::Identity(); }

Eigen::Matrix3d KalmanEstimator::J_std() const noexcept {
  Eigen::Matrix3d s;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) s(i, j) = std::sqrt(P_(3 * i + j, 3 * i + j));
  return s;
}

EstimatorStatus KalmanEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  // Time update: one period of random walk, whatever the sample.
  Matrix9d P_pred = P_;
  P_pred.diagonal().array() += q_;
  if (const auto early = screen(I_dW, I_dT)) {
    if (P_pred.allFinite()) P_ = P_pred;
    return *early;
  }
  // Measurement update. H = blockdiag(dW^T, dW^T, dW^T).
  Eigen::Matrix<double, 3, 9> H = Eigen::Matrix<double, 3, 9>::Zero();
  for (int i = 0; i < 3; ++i) H.block<1, 3>(i, 3 * i) = I_dW.transpose();
  const Eigen::Matrix<double, 9, 3> PHt = P_pred * H.transpose();
  Eigen::Matrix3d S = H * PHt;
  S.diagonal().array() += r_;
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return finish(EstimatorStatus::kReverted);
  // K = P H^T S^-1  <=>  K^T = S^-1 (P H^T)^T  (S symmetric).
  const Eigen::Matrix<double, 9, 3> K = llt.solve(PHt.transpose()).transpose();
  // innovation_ = dT - J dW = dT - H x.
  const Eigen::Matrix<double, 9, 1> dx = K * innovation_;
  Eigen::Matrix3d candidate = J_;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) candidate(i, j) += dx(3 * i + j);
  const Matrix9d IKH = Matrix9d::Identity() - K * H;
  Matrix9d P = IKH * P_pred * IKH.transpose();
  P.noalias() += r_ * K * K.transpose();
  P = 0.5 * (P + P.transpose()).eval();
  if (!P.allFinite()) return finish(EstimatorStatus::kReverted);
  const EstimatorStatus status = commit(candidate);
  if (status == EstimatorStatus::kUpdated) P_ = P;
  return status;
}

std::unique_ptr<JacobianEstimator> KalmanEstimator::clone() const { return std::make_unique<KalmanEstimator>(*this); }

}  // namespace freewrist
