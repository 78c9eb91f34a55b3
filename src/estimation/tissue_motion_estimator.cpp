#include "freewrist/estimation/tissue_motion_estimator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Cholesky>

namespace freewrist {

using estimation_detail::positive_finite;
using estimation_detail::require;

namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
using Vector6d = Eigen::Matrix<double, 6, 1>;

/// The bank works on block sums of 0.1 s: far above the breathing band's
/// Nyquist needs, ten times fewer fits than samples.
constexpr double kBlockDurationS = 0.1;
/// dW enters the bank's fits in millimetres (a well-scaled Gram matrix).
constexpr double kMotionScaleM = 1e-3;
/// Ridge on the fit's dW coefficients (in mm units): with the robot still
/// they are unobservable, and a prior of (0.1 x 1 mm)^2 against the block
/// noise (5 um)^2 keeps the fit defined (2.5e-3).
constexpr double kMotionRidge = 2.5e-3;
/// Ridge on a bin's sinusoid, relative to its own energy: a sinusoid the
/// motion explains (the robot moving at that frequency) scores no power.
constexpr double kSinusoidRidge = 1e-3;
/// A peak is breathing only above this many times the measurement variance:
/// noise alone explains at most 2 coefficients x 3 axes x sigma^2 per bin on
/// average (a block sum telescopes the encoders' quantisation: its noise is
/// one sample's), so 30 sigma^2 is 5 times that.
constexpr double kDetectionVariances = 30.0;

}  // namespace

void TissueMotionConfig::validate(const char* prefix) const {
  const auto positive = [prefix](double value, const char* field, const char* reason) {
    require(positive_finite(value), prefix, field, reason);
  };
  const auto non_negative = [prefix](double value, const char* field, const char* reason) {
    require(std::isfinite(value) && value >= 0.0, prefix, field, reason);
  };
  positive(sample_period_s, "sample_period_s", "must be finite and > 0 (s)");
  positive(measurement_noise_m, "measurement_noise_m", "must be finite and > 0 (m)");
  positive(J_prior_std_lateral, "J_prior_std_lateral", "must be finite and > 0");
  positive(J_prior_std_axial, "J_prior_std_axial", "must be finite and > 0");
  non_negative(J_change_per_m, "J_change_per_m", "must be finite and >= 0 (1/m)");
  require(!std::isnan(J_memory_s) && J_memory_s > sample_period_s, prefix, "J_memory_s",
          "must be > sample_period_s (s; +inf: never forget)");
  positive(breathing_amplitude_prior_m, "breathing_amplitude_prior_m", "must be finite and > 0 (m)");
  non_negative(breathing_drift_m_per_sqrt_s, "breathing_drift_m_per_sqrt_s", "must be finite and >= 0");
  positive(drift_velocity_prior_m_s, "drift_velocity_prior_m_s", "must be finite and > 0 (m/s)");
  non_negative(drift_velocity_walk_m_s_per_sqrt_s, "drift_velocity_walk_m_s_per_sqrt_s", "must be finite and >= 0");
  positive(min_frequency_hz, "min_frequency_hz", "must be finite and > 0 (Hz)");
  positive(max_frequency_hz, "max_frequency_hz", "must be finite and > 0 (Hz)");
  require(max_frequency_hz > min_frequency_hz, prefix, "max_frequency_hz", "must be above min_frequency_hz");
  require(max_frequency_hz < 0.25 / sample_period_s, prefix, "max_frequency_hz",
          "must be below a quarter of the sample rate");
  positive(frequency_step_hz, "frequency_step_hz", "must be finite and > 0 (Hz)");
  const double bins = (max_frequency_hz - min_frequency_hz) / frequency_step_hz + 1.0;
  require(bins >= 3.0 && bins <= TissueMotionEstimator::kMaxFrequencyBins + 1e-9, prefix, "frequency_step_hz",
          "must give 3 to 128 bins between min_frequency_hz and max_frequency_hz");
  require(std::isfinite(initial_frequency_hz) && initial_frequency_hz >= min_frequency_hz &&
              initial_frequency_hz <= max_frequency_hz,
          prefix, "initial_frequency_hz", "must be within [min_frequency_hz, max_frequency_hz]");
  require(positive_finite(frequency_memory_s) && frequency_memory_s > 10.0 * sample_period_s, prefix,
          "frequency_memory_s", "must be finite and > 10 sample periods (s)");
  positive(max_tissue_speed_m_s, "max_tissue_speed_m_s", "must be finite and > 0 (m/s)");
}

TissueMotionEstimator::TissueMotionEstimator(const Eigen::Matrix3d& J0, const TissueMotionConfig& config,
                                             double r_eps, const EstimatorLimits& limits)
    : JacobianEstimator("TissueMotionEstimator", J0, r_eps, limits), config_(config) {
  config_.validate("TissueMotionEstimator.config");
  const double dt = config_.sample_period_s;
  bins_ = static_cast<int>(std::lround((config_.max_frequency_hz - config_.min_frequency_hz) /
                                       config_.frequency_step_hz)) + 1;
  if (bins_ > kMaxFrequencyBins) bins_ = kMaxFrequencyBins;
  measurement_variance_ = config_.measurement_noise_m * config_.measurement_noise_m;
  const double lateral = config_.J_prior_std_lateral * config_.J_prior_std_lateral;
  J_bound_ = Eigen::Vector3d(lateral, config_.J_prior_std_axial * config_.J_prior_std_axial, lateral).asDiagonal();
  forgetting_ = std::isinf(config_.J_memory_s) ? 0.0 : dt / config_.J_memory_s;
  q_phasor_ = config_.breathing_drift_m_per_sqrt_s * config_.breathing_drift_m_per_sqrt_s * dt;
  q_velocity_ = config_.drift_velocity_walk_m_s_per_sqrt_s * config_.drift_velocity_walk_m_s_per_sqrt_s * dt;
  kappa_sq_ = config_.J_change_per_m * config_.J_change_per_m;
  gate_still_m_ = config_.max_tissue_speed_m_s * dt + 6.0 * config_.measurement_noise_m;
  block_samples_ = std::max(1, static_cast<int>(std::lround(kBlockDurationS / dt)));
  const double block_s = block_samples_ * dt;
  bank_decay_ = std::exp(-block_s / config_.frequency_memory_s);
  for (int j = 0; j < bins_; ++j) {
    Bin& bin = bank_[static_cast<std::size_t>(j)];
    const double step = kTwoPi * bin_frequency_hz(j) * block_s;
    bin.step_re = std::cos(step);
    bin.step_im = std::sin(step);
  }
  reset_state();
}

void TissueMotionEstimator::reset_state() noexcept {
  X_.setZero();
  X_.topRows<3>() = J_.transpose();  // column i = row i of J
  P_.setZero();
  P_.topLeftCorner<3, 3>() = J_bound_;
  const double a = config_.breathing_amplitude_prior_m, v = config_.drift_velocity_prior_m_s;
  P_(3, 3) = P_(4, 4) = a * a;
  P_(5, 5) = v * v;
  frequency_hz_ = config_.initial_frequency_hz;
  for (int j = 0; j < bins_; ++j) {
    Bin& bin = bank_[static_cast<std::size_t>(j)];
    bin.phase_re = 1.0;
    bin.phase_im = 0.0;
    bin.ss.setZero();
    bin.sz.setZero();
    bin.sr.setZero();
  }
  power_.fill(0.0);
  zz_.setZero();
  zr_.setZero();
  block_r_.setZero();
  block_dW_.setZero();
  block_fill_ = 0;
  blocks_ = 0;
  c_reference_.setZero();
  drift_sum_.setZero();
}

void TissueMotionEstimator::begin_sequence_state() noexcept {
  c_reference_ = X_.row(3).transpose();
  drift_sum_.setZero();
}

void TissueMotionEstimator::feed_bank(const Eigen::Vector3d& r, const Eigen::Vector3d& dW, bool usable) noexcept {
  if (usable) {
    block_r_ += r;
    block_dW_ += dW;
  }
  if (++block_fill_ >= block_samples_) close_block();
}

void TissueMotionEstimator::close_block() noexcept {
  // The block's sums enter every bin's fit: r ~ s a + z b, z = [dW / scale, 1].
  Eigen::Vector4d z;
  z << block_dW_ / kMotionScaleM, 1.0;
  const double lambda = bank_decay_;
  zz_ = lambda * zz_ + z * z.transpose();
  zr_ = lambda * zr_ + z * block_r_.transpose();
  Eigen::Matrix4d A = zz_;
  A.diagonal().head<3>().array() += kMotionRidge;
  const Eigen::Matrix4d A_inverse = A.ldlt().solve(Eigen::Matrix4d::Identity());
  const Matrix43d A_inverse_zr = A_inverse * zr_;
  int best = 0;
  double best_power = -1.0, total = 0.0;
  for (int j = 0; j < bins_; ++j) {
    Bin& bin = bank_[static_cast<std::size_t>(j)];
    const Eigen::Vector2d sinusoid(bin.phase_re, bin.phase_im);
    bin.ss = lambda * bin.ss + sinusoid * sinusoid.transpose();
    bin.sz = lambda * bin.sz + sinusoid * z.transpose();
    bin.sr = lambda * bin.sr + sinusoid * block_r_.transpose();
    // What the sinusoid explains once z is projected out (Schur complements):
    // M = ss - sz A^-1 zs, m = sr - sz A^-1 zr, power = tr(m^T M^-1 m).
    Eigen::Matrix2d M = bin.ss - bin.sz * A_inverse * bin.sz.transpose();
    const Matrix23d m = bin.sr - bin.sz * A_inverse_zr;
    M.diagonal().array() += kSinusoidRidge * 0.5 * bin.ss.trace();
    const double det = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
    double power = 0.0;
    if (det > 0.0) {
      Eigen::Matrix2d M_inverse;
      M_inverse << M(1, 1), -M(0, 1), -M(1, 0), M(0, 0);
      power = (m.transpose() * M_inverse * m).trace() / det;
    }
    if (!std::isfinite(power) || power < 0.0) power = 0.0;
    power_[static_cast<std::size_t>(j)] = power;
    total += power;
    if (power > best_power) {
      best_power = power;
      best = j;
    }
    // The next block's phase.
    const double re = bin.phase_re * bin.step_re - bin.phase_im * bin.step_im;
    const double im = bin.phase_re * bin.step_im + bin.phase_im * bin.step_re;
    const double norm = std::sqrt(re * re + im * im);
    bin.phase_re = re / norm;
    bin.phase_im = im / norm;
  }
  block_r_.setZero();
  block_dW_.setZero();
  block_fill_ = 0;
  // No peak yet: fewer blocks than the fit's six unknowns, or a flat spectrum.
  if (blocks_ < 6) ++blocks_;
  if (blocks_ < 6 || !std::isfinite(total) || !(best_power * bins_ > (1.0 + 1e-9) * total) ||
      !(best_power > kDetectionVariances * measurement_variance_))
    return;
  double offset = 0.0;
  if (best > 0 && best < bins_ - 1) {
    const double left = power_[static_cast<std::size_t>(best - 1)], right = power_[static_cast<std::size_t>(best + 1)];
    if (left > 0.0 && right > 0.0) {
      // A peak of exponentially forgotten data is Lorentzian: 1 / power is a
      // parabola in the frequency offset; its vertex is the peak.
      const double a = 1.0 / left, b = 1.0 / best_power, c = 1.0 / right;
      const double curvature = a - 2.0 * b + c;
      if (curvature > 0.0) offset = std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
    }
  }
  frequency_hz_ = bin_frequency_hz(best) + offset * config_.frequency_step_hz;
}

EstimatorStatus TissueMotionEstimator::update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept {
  const double dt = config_.sample_period_s;
  const double theta = kTwoPi * frequency_hz_ * dt;
  const double cos_t = std::cos(theta), sin_t = std::sin(theta);

  // Time update: the phasors rotate by theta, J's covariance relaxes toward
  // its bound D, the tissue states random-walk.
  StateMatrix X = X_;
  Eigen::Matrix2d R;
  R << cos_t, -sin_t, sin_t, cos_t;
  X.middleRows<2>(3) = (R * X_.middleRows<2>(3)).eval();
  Matrix6d P = P_;
  P.middleRows<2>(3) = (R * P.middleRows<2>(3)).eval();
  P.middleCols<2>(3) = (P.middleCols<2>(3) * R.transpose()).eval();
  if (forgetting_ > 0.0) {
    // [sqrt(1-e) I, 0; 0, I] P [..]^T + [e D, 0; 0, 0]: stays PSD, P_JJ <= D stays true.
    const double keep = std::sqrt(1.0 - forgetting_);
    P.topLeftCorner<3, 3>() = (1.0 - forgetting_) * P.topLeftCorner<3, 3>() + forgetting_ * J_bound_;
    P.topRightCorner<3, 3>() *= keep;
    P.bottomLeftCorner<3, 3>() *= keep;
  }
  P(3, 3) += q_phasor_;
  P(4, 4) += q_phasor_;
  P(5, 5) += q_velocity_;

  const auto early = screen(I_dW, I_dT);  // innovation_ = dT - J dW (a priori J)
  const Eigen::Vector3d tissue_free = innovation_;  // the tissue's motion plus J's error along dW
  // A sample that does not enter the state (rejected, or an update reverted)
  // still lets the time go on: the breathing keeps its phase.
  const auto time_update_only = [&](EstimatorStatus status) noexcept {
    X_ = X;
    P_ = P;
    feed_bank(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), false);
    drift_sum_ += dt * X_.row(5).transpose();
    return status;
  };
  if (early && *early == EstimatorStatus::kRejected) return time_update_only(*early);
  const bool excited = !early;  // else kSkipped: |dW| < r_eps, a measurement of the tissue alone

  // J changes with the pose: its covariance grows along the motion.
  Matrix6d P_prior = P;
  if (excited) P_prior.topLeftCorner<3, 3>().noalias() += kappa_sq_ * I_dW * I_dW.transpose();

  // Measurement: dT_i = h . X(:, i) + noise, h = [dW, 1 - cos, -sin, dt].
  // Without excitation the J part of h and J's gain are zero (J is taken as
  // known: y = dT - J dW), so J does not move at all.
  Vector6d h;
  h << I_dW, 1.0 - cos_t, -sin_t, dt;
  const Eigen::Vector3d innovation = I_dT - X.transpose() * h;  // same e either way
  innovation_ = innovation;  // health's a-priori error: with the tissue's predicted motion
  // No breathing or creep moves that fast, nor J's prior error along dW: a glitch.
  const double gate = gate_still_m_ + (excited ? 3.0 * std::sqrt(I_dW.dot(J_bound_ * I_dW)) : 0.0);
  if (!(innovation.squaredNorm() <= gate * gate)) {
    if (!excited) --counts_.skipped;  // screen() counted it as skipped
    return time_update_only(finish(EstimatorStatus::kRejected));
  }
  if (!excited) h.head<3>().setZero();
  const Vector6d g = P_prior * h;
  const double S = h.dot(g) + measurement_variance_;
  Vector6d K = g / S;
  if (!excited) K.head<3>().setZero();
  // Joseph form for any gain: (I - K h^T) P (I - K h^T)^T + r K K^T.
  Matrix6d P_new = P_prior - K * g.transpose() - g * K.transpose() + S * K * K.transpose();
  P_new = (0.5 * (P_new + P_new.transpose())).eval();
  StateMatrix X_new = X;
  if (excited) {
    X_new.noalias() += K * innovation.transpose();
  } else {
    X_new.bottomRows<3>().noalias() += K.tail<3>() * innovation.transpose();
  }
  if (!X_new.allFinite() || !P_new.allFinite()) {
    // Cannot happen with validated parameters and screened samples; kept as a guard.
    return time_update_only(excited ? finish(EstimatorStatus::kReverted) : EstimatorStatus::kSkipped);
  }

  EstimatorStatus status = EstimatorStatus::kSkipped;
  if (excited) {
    status = commit(X_new.topRows<3>().transpose());
    if (status == EstimatorStatus::kReverted) return time_update_only(status);  // J and the sample's effects as before
  }
  X_ = X_new;
  P_ = P_new;
  feed_bank(tissue_free, I_dW, true);
  drift_sum_ += dt * X_.row(5).transpose();
  return status;
}

TissueMotionEstimate TissueMotionEstimator::tissue_motion() const noexcept {
  TissueMotionEstimate t;
  t.modelled = true;
  const Eigen::Vector3d c = X_.row(3).transpose(), s = X_.row(4).transpose(), v = X_.row(5).transpose();
  t.I_displacement_m = c - c_reference_ + drift_sum_;
  t.I_velocity_m_s = v - kTwoPi * frequency_hz_ * s;
  t.I_breathing_m = c;
  t.I_breathing_amplitude_m = (c.array().square() + s.array().square()).sqrt().matrix();
  t.breathing_frequency_hz = frequency_hz_;
  return t;
}

std::unique_ptr<JacobianEstimator> TissueMotionEstimator::clone() const {
  return std::make_unique<TissueMotionEstimator>(*this);
}

}  // namespace freewrist
