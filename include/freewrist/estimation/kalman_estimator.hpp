// Kalman filter on x = vec(J) (beyond the paper): 9 states, row-major
// (x = [J00 J01 J02 J10 ... J22]), random-walk model.
//
//   time update (every call, one 10 ms period):   P <- P + q I9
//   measurement (||dW_k|| >= r_eps):  dT_k = H x + v,  H = blockdiag(dW^T, dW^T, dW^T) (3x9),
//                                     v ~ N(0, r I3)
//     S = H P H^T + r I3;  K = P H^T S^-1;  x <- x + K (dT_k - H x)
//     P <- (I - K H) P (I - K H)^T + r K K^T      (Joseph form), symmetrised
//
// process_noise q: variance of the change of each entry of J per update
// (how fast J may drift: q = 1e-6 lets an entry wander by ~0.01 per second);
// measurement_noise r: variance of each component of dT (m^2; 1e-10 = 10 um);
// p0: initial variance of each entry (the prior J0 +- sqrt(p0)).
// covariance() exposes P; the standard deviation of J(i, j) is
// sqrt(P(3i + j, 3i + j)). A REVERTED call leaves x and P as they were
// before the call; SKIPPED and REJECTED calls still run the time update.
#pragma once

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

using Matrix9d = Eigen::Matrix<double, 9, 9>;

class KalmanEstimator final : public JacobianEstimator {
 public:
  /// process_noise >= 0, measurement_noise > 0 (m^2), p0 > 0; ConfigError names the parameter.
  static constexpr double kDefaultProcessNoise = 1e-6;
  static constexpr double kDefaultMeasurementNoise = 1e-10;
  static constexpr double kDefaultP0 = 0.1;
  explicit KalmanEstimator(const Eigen::Matrix3d& J0, double process_noise = kDefaultProcessNoise,
                           double measurement_noise = kDefaultMeasurementNoise, double p0 = kDefaultP0,
                           double r_eps = kDefaultREps, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "kalman"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  double process_noise() const noexcept { return q_; }
  double measurement_noise() const noexcept { return r_; }
  double p0() const noexcept { return p0_; }
  /// Covariance of vec(J) (row-major order), 9x9.
  const Matrix9d& covariance() const noexcept { return P_; }
  /// Standard deviation of each entry of J.
  Eigen::Matrix3d J_std() const noexcept;

 protected:
  void reset_state() noexcept override;

 private:
  double q_;
  double r_;
  double p0_;
  Matrix9d P_;
};

}  // namespace freewrist
