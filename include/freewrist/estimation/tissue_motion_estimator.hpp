// J together with the tissue's own motion (beyond the paper): v_T = J v_W + d(t),
// d = breathing (a sinusoid of unknown frequency, slowly drifting amplitude
// and phase) + drift (creep). docs/estimation.md §3 derives it; in short, per
// 10 ms sample k and axis i of the insertion frame:
//
//   dT_i,k = J_i. dW_k + (c_i,k - c_i,k-1) + v_i,k dt + noise
//
// with [c_i, s_i] the breathing phasor of axis i, rotating by theta = 2 pi f dt
// per sample (c_k-1 = cos(theta) c_k + sin(theta) s_k), and v_i a random-walk
// drift velocity. The measurement row h = [dW^T, 1 - cos theta, -sin theta, dt]
// is the same for the three axes, so one 6x6 covariance P serves three state
// columns X(:, i) = [J_i0 J_i1 J_i2 c_i s_i v_i] (a Kalman filter per axis with
// shared gain, like RLS's shared P).
//
// Excitation: J's covariance grows along the motion (J_change_per_m^2 dW dW^T:
// J varies with the pose) and relaxes toward its prior bound D (J_memory_s);
// a sample with |dW| < r_eps is a measurement of the tissue states only (the
// J part of h is zero and J's gain is zero: J bit for bit unchanged, SKIPPED).
// The frequency f: a bank of least-squares fits over [min, max]_frequency_hz,
// updated every 0.1 s on block sums of the part of dT that J dW does not
// explain, r = dT - J dW: per bin, the power of the sinusoid's fit once the
// motion dW (J's remaining error) and a constant (the drift) are projected
// out, so the robot's own motion is not read as breathing. f = the power
// peak, refined by a parabola through 1 / power, once the peak explains more
// than noise could (30 measurement variances); else f keeps its value.
//
// Statuses as every estimator: REJECTED (non-finite, beyond max_step, or an
// a-priori error no tissue motion explains: max_tissue_speed_m_s) and
// REVERTED (the candidate J fails the guard) run the time update only: the
// sample takes no part, but the breathing goes on (a call is one period);
// SKIPPED updates the tissue states and f, J bit for bit unchanged.
// update() never throws and never allocates (fixed-size Eigen, std::array).
#pragma once

#include <array>

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

/// Parameters of TissueMotionEstimator (validated by validate(): ConfigError
/// "TissueMotionEstimator.config.<field>: ..."). Defaults in docs/estimation.md §3.
struct TissueMotionConfig {
  /// Period of update() (the estimator's rate).
  double sample_period_s = 0.01;
  /// Standard deviation of each component of dT's measurement noise: the
  /// tip quantisation of the 131072-count wrist encoders is 12 um at 0.25 m
  /// (3.5 um rms per axis and sample, 5 um rms once differenced).
  double measurement_noise_m = 5e-6;
  /// Prior (and bound) of the standard deviation of J around J0: its lateral
  /// columns (the effect of W's x and z) and its axial column (W's y). A
  /// lateral gain -(L-d)/d lies within +-0.3 of the paper's -0.15 for pivots
  /// 0.16-0.23 m from W; an axial push slides the rigid probe along itself
  /// (column y = (0, 1, 0) within a few hundredths).
  double J_prior_std_lateral = 0.3;
  double J_prior_std_axial = 0.05;
  /// How much J may change per metre of W's motion (1 sigma, 1/m): the depth
  /// row changes as d J_yx / d W_x = -(1 - J_xx)^2 / L ~ 5 /m; twice that.
  double J_change_per_m = 10.0;
  /// Time for J's uncertainty to relax back to its prior without motion
  /// (creep moves the pivot over tens of seconds). +inf: never.
  double J_memory_s = 300.0;
  /// Prior peak amplitude of the breathing per axis.
  double breathing_amplitude_prior_m = 2e-3;
  /// Random walk of the breathing phasor (amplitude and phase drift), m per sqrt(s).
  double breathing_drift_m_per_sqrt_s = 1e-4;
  /// Prior standard deviation of the drift (creep) velocity per axis.
  double drift_velocity_prior_m_s = 1e-3;
  /// Random walk of the drift velocity, m/s per sqrt(s).
  double drift_velocity_walk_m_s_per_sqrt_s = 1e-5;
  /// The breathing frequency before the bank has seen any motion.
  double initial_frequency_hz = 0.25;
  /// The band and the spacing of the frequency bank (at most kMaxFrequencyBins bins).
  double min_frequency_hz = 0.1;
  double max_frequency_hz = 0.6;
  double frequency_step_hz = 0.01;
  /// Memory of the bank's fits (exponential forgetting): the peak's
  /// half-power half-width is about 1 / (2 pi memory), 0.016 Hz at 10 s.
  double frequency_memory_s = 10.0;
  /// The fastest tissue motion the model accepts: a sample whose a-priori
  /// error exceeds max_tissue_speed_m_s dt + 3 sigma of J's prior along dW
  /// + 6 noise sigmas is a glitch (REJECTED), not breathing: 2 mm of
  /// breathing at 0.6 Hz moves at 7.5 mm/s at most.
  double max_tissue_speed_m_s = 0.02;

  /// Throws ConfigError("<prefix>.<field>: ...") for an invalid field.
  void validate(const char* prefix = "TissueMotionConfig") const;
};

class TissueMotionEstimator final : public JacobianEstimator {
 public:
  static constexpr int kMaxFrequencyBins = 128;
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  /// X(:, i) = [J_i0 J_i1 J_i2 c_i s_i v_i] for axis i of the insertion frame.
  using StateMatrix = Eigen::Matrix<double, 6, 3>;

  /// J0 the prior mean of J; config validated; r_eps and limits as every estimator.
  explicit TissueMotionEstimator(const Eigen::Matrix3d& J0, const TissueMotionConfig& config = {},
                                 double r_eps = kDefaultREps, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "tissue-motion"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;
  TissueMotionEstimate tissue_motion() const noexcept override;

  const TissueMotionConfig& config() const noexcept { return config_; }
  /// The state columns (see StateMatrix) and their shared covariance.
  const StateMatrix& state() const noexcept { return X_; }
  const Matrix6d& covariance() const noexcept { return P_; }
  /// The frequency the phasors rotate at (Hz).
  double breathing_frequency_hz() const noexcept { return frequency_hz_; }
  int frequency_bins() const noexcept { return bins_; }
  /// Centre frequency of bin j (Hz).
  double bin_frequency_hz(int j) const noexcept { return config_.min_frequency_hz + j * config_.frequency_step_hz; }
  /// The bank's power at bin j (m^2, summed over the three axes): how much of
  /// r's (exponentially weighted) square sum a sinusoid at that frequency
  /// explains beyond dW and a constant. 0 before the first block.
  double bin_power(int j) const noexcept { return j >= 0 && j < bins_ ? power_[static_cast<std::size_t>(j)] : 0.0; }

 protected:
  void reset_state() noexcept override;
  void begin_sequence_state() noexcept override;

 private:
  using Matrix24d = Eigen::Matrix<double, 2, 4>;
  using Matrix23d = Eigen::Matrix<double, 2, 3>;
  using Matrix43d = Eigen::Matrix<double, 4, 3>;
  /// One frequency of the bank: the sums of its sinusoid s = [cos, sin] with
  /// itself, with z = [dW / motion scale, 1] and with r (block sums, forgotten).
  struct Bin {
    double phase_re = 1.0, phase_im = 0.0;  // e^{i w t} at the current block
    double step_re = 1.0, step_im = 0.0;    // e^{i w (block duration)}
    Eigen::Matrix2d ss = Eigen::Matrix2d::Zero();
    Matrix24d sz = Matrix24d::Zero();
    Matrix23d sr = Matrix23d::Zero();
  };
  void feed_bank(const Eigen::Vector3d& r, const Eigen::Vector3d& dW, bool usable) noexcept;
  void close_block() noexcept;

  TissueMotionConfig config_;
  int bins_ = 0;
  int block_samples_ = 1;
  double measurement_variance_ = 0.0;
  Eigen::Matrix3d J_bound_;  // D: the prior covariance of each row of J, and its bound
  double forgetting_ = 0.0;  // dt / J_memory_s
  double q_phasor_ = 0.0, q_velocity_ = 0.0, kappa_sq_ = 0.0;
  double gate_still_m_ = 0.0;  // max_tissue_speed_m_s dt + 6 noise sigmas
  double bank_decay_ = 1.0;  // per block
  // The learned state (reset_state() sets it).
  StateMatrix X_;
  Matrix6d P_;
  double frequency_hz_ = 0.0;
  std::array<Bin, kMaxFrequencyBins> bank_{};
  std::array<double, kMaxFrequencyBins> power_{};
  Eigen::Matrix4d zz_ = Eigen::Matrix4d::Zero();
  Matrix43d zr_ = Matrix43d::Zero();
  Eigen::Vector3d block_r_, block_dW_;
  int block_fill_ = 0;
  int blocks_ = 0;  // blocks seen (counted up to 6)
  Eigen::Vector3d c_reference_;  // c at the start of the sequence
  Eigen::Vector3d drift_sum_;    // sum of v dt since the start of the sequence
};

}  // namespace freewrist
