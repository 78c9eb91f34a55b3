// The interface every online estimator of the interaction matrix J follows
// (v_T = J v_W, docs/estimation.md), and what they share: the status of one update,
// the health record, the screening of a sample, the ill-conditioning guard
// and the safe (clamped) inverse used for targeting.
//
// Estimators are maths on samples: Eigen only, no hardware, no control law.
// Every vector is in the insertion frame (prefix I_: y along the probe axis,
// x and z lateral; see insertion_frame.hpp), in which the paper gives every J.
//
// Real-time contract (docs/architecture.md; KDL SolverI): constructors and reset(J0)
// validate and throw ConfigError naming the field; update(), update_absolute(),
// J(), safe_inverse() and health() never throw and never allocate, and a
// non-finite input never enters the state. Not thread-safe: one estimator per
// thread. A controller holds a JacobianEstimator& (or pointer) and can be
// handed another estimator at run time.
//
// Each concrete estimator lives in its own header and source file:
//   fixed_estimator       constant J (fixed lever arm / fixed RCM baseline)
//   alam_estimator        Adaptable Lever Arm Model (Eq. 5-7, Algorithm 1)
//   broyden_estimator     Broyden update (Eq. 10-13, Algorithm 2)
//   rls_estimator         recursive least squares on the full 3x3, forgetting factor
//   kalman_estimator      Kalman filter on vec(J), random walk, covariance exposed
//   leaky_broyden_estimator  Broyden with leakage toward a prior J
//   fulcrum_estimator     least-squares pivot (trocar) point, lever-arm J
//   tissue_motion_estimator  J together with the tissue's own motion (breathing, creep)
// See docs/estimation.md for the equations.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>

#include <Eigen/Core>

namespace freewrist {

/// What one call to update() / update_absolute() did with its sample.
enum class EstimatorStatus : std::uint8_t {
  /// The sample was used: J is the new estimate (FixedEstimator: accepted, J constant).
  kUpdated = 0,
  /// The sample carries too little information (|dW| < r_eps, or an
  /// estimator-specific lack of excitation): J keeps its value. Time updates
  /// that need no sample still run (Kalman prediction, the leak of
  /// LeakyBroydenEstimator).
  kSkipped = 1,
  /// Non-finite input, or a step beyond EstimatorLimits::max_step_m: the
  /// sample never entered the state; J keeps its value but for the time
  /// updates that need no sample (as for kSkipped: the leak of
  /// LeakyBroydenEstimator, the Kalman prediction).
  kRejected = 2,
  /// The update would have made J non-finite, ill-conditioned or too large
  /// (EstimatorLimits): the estimator kept its last good J (and covariance).
  kReverted = 3,
  /// First absolute sample of a sequence (update_absolute): stored, nothing
  /// to difference yet; J keeps its value.
  kPrimed = 4,
};

const char* to_string(EstimatorStatus status) noexcept;

/// Bounds shared by every estimator, checked at construction (ConfigError).
struct EstimatorLimits {
  /// Revert bound. A candidate J is refused (status kReverted) when its
  /// Frobenius condition number kappa_F = ||J||_F ||J^-1||_F exceeds this.
  /// kappa_F is cheap (cofactors, no SVD) and brackets the 2-norm one:
  /// kappa_2 <= kappa_F <= 3 kappa_2. Physical J span kappa_2 ~ 1 (free
  /// space) to ~250 (pivot 1 mm from the tip of a 0.25 m probe), hence 1e3.
  double max_condition = 1e3;
  /// Revert bound on ||J||_F: the largest physical lateral gain is about
  /// (L - d) / d ~ 50 for a pivot 5 mm in front of W; 1e3 catches run-away
  /// estimates long before overflow.
  double max_norm = 1e3;
  /// |dW| or |dT| beyond this per sample (10 ms) is not a motion of the
  /// probe but a glitch (encoder wrap, tracking loss, 1e300): kRejected.
  /// 0.1 m per 10 ms is 10 m/s, 50 times the robot's set-point speed limit.
  double max_step_m = 0.1;

  /// Throws ConfigError("<prefix>.<field>: ...") for an invalid field (an
  /// estimator passes "<Owner>.limits").
  void validate(const char* prefix) const;
};

/// Health record of an estimator (cheap to query, no allocation).
struct EstimatorHealth {
  std::uint64_t updates_applied = 0;  // kUpdated
  std::uint64_t skipped = 0;          // kSkipped
  std::uint64_t rejected = 0;         // kRejected
  std::uint64_t reverted = 0;         // kReverted
  std::uint64_t primed = 0;           // kPrimed
  /// 2-norm condition number of the current J (computed when queried).
  double condition_number = 0.0;
  /// |dT - J_{k-1} dW| of the last screened sample (the a-priori error of
  /// the estimate, what a controller would have suffered), metres; NaN
  /// before the first finite sample.
  double last_innovation_m = 0.0;
  /// Status of the last call (kPrimed before any).
  EstimatorStatus last_status = EstimatorStatus::kPrimed;
};

/// Smallest singular value the safe inverse lets through (see safe_inverse()).
/// 0.05 caps the targeting gain ||J^-1|| at 20: a lateral J of -(L-d)/d below
/// 0.05 means a pivot within 12 mm of the tip of a 0.25 m probe, where a
/// 1 mm tip correction would already ask for more than 2 cm at W.
inline constexpr double kSafeInverseMinSingularValue = 0.05;

/// The paper's J_init = diag(-0.15, 1, -0.15) (Sec. 3.2, insertion frame): where
/// the online estimators start by default.
inline Eigen::Matrix3d paper_initial_J() { return Eigen::Vector3d(-0.15, 1.0, -0.15).asDiagonal(); }
/// The paper's fixed RCM J = diag(-1.55, 1, -1.55): the fixed-model baseline
/// and the targeting fallback when the estimator goes stale.
inline Eigen::Matrix3d paper_fixed_rcm_J() { return Eigen::Vector3d(-1.55, 1.0, -1.55).asDiagonal(); }

/// Inverse of J with its singular values clamped from below: V diag(1 /
/// max(s_i, min_singular_value)) U^T. Equal to J^-1 when every s_i >=
/// min_singular_value; otherwise ||result||_2 = 1 / min_singular_value. A
/// non-finite J or min_singular_value <= 0 gives the zero matrix (no motion).
/// singular_values_out (optional) receives J's singular values, largest first
/// (NaN for a non-finite J), from the same decomposition.
Eigen::Matrix3d clamped_inverse(const Eigen::Matrix3d& J, double min_singular_value = kSafeInverseMinSingularValue,
                                Eigen::Vector3d* singular_values_out = nullptr) noexcept;

/// Frobenius condition number ||J||_F ||J^-1||_F (+inf when singular or non-finite).
double frobenius_condition_number(const Eigen::Matrix3d& J) noexcept;

/// The tip motion the tissue makes on its own (breathing, creep), as an
/// estimator that models it sees it: per 10 ms sample
///   dT_k = J dW_k + (d_k - d_{k-1}) + noise.
/// Insertion frame, metres and seconds. Estimators that read all of dT as
/// J dW (every one but TissueMotionEstimator) report modelled = false and
/// zeros (NaN frequency).
struct TissueMotionEstimate {
  bool modelled = false;
  /// d since the start of the sequence (construction, reset(), begin_sequence()):
  /// breathing plus drift (creep).
  Eigen::Vector3d I_displacement_m = Eigen::Vector3d::Zero();
  /// d's velocity at the last sample.
  Eigen::Vector3d I_velocity_m_s = Eigen::Vector3d::Zero();
  /// The breathing part of d alone at the last sample (a zero-mean oscillation).
  Eigen::Vector3d I_breathing_m = Eigen::Vector3d::Zero();
  /// Peak amplitude of the breathing per axis.
  Eigen::Vector3d I_breathing_amplitude_m = Eigen::Vector3d::Zero();
  /// The estimated breathing frequency (Hz); NaN when not modelled.
  double breathing_frequency_hz = std::numeric_limits<double>::quiet_NaN();
};

/// The paper's dead zone r_eps (m) on |dW|, every estimator's default.
inline constexpr double kDefaultREps = 1e-4;

class JacobianEstimator {
 public:
  virtual ~JacobianEstimator() = default;

  /// Short identifier ("broyden", "alam", ...), as used by `freewrist replay`.
  virtual const char* name() const noexcept = 0;

  /// One 10 ms step: I_dW = W_k - W_{k-1}, I_dT = T_k - T_{k-1} (metres,
  /// insertion frame). Never throws, never allocates.
  virtual EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept = 0;

  /// One 10 ms step from absolute samples: differences against the previous
  /// finite sample and calls update(). The first call of a sequence only
  /// stores the sample (kPrimed). A non-finite sample is rejected and not
  /// stored; a finite one always becomes the new reference, even when its
  /// step is rejected as a glitch (so one jump does not lock the estimator).
  /// Do not mix update() and update_absolute() in one sequence without
  /// begin_sequence(): update() does not advance the stored sample (except
  /// in FulcrumEstimator, which tracks the absolute pose).
  virtual EstimatorStatus update_absolute(const Eigen::Vector3d& I_W, const Eigen::Vector3d& I_T) noexcept;

  /// Forget the stored absolute sample: the next update_absolute() primes.
  /// J and the learned state are kept (an estimator that reports quantities
  /// "since the start of the sequence" restarts them: begin_sequence_state()).
  void begin_sequence() noexcept {
    has_sample_ = false;
    begin_sequence_state();
  }

  /// Back to the construction state: J = J0, counters, windows and
  /// covariances cleared, no stored sample.
  void reset() noexcept;
  /// Same with a new J0 (validated like at construction: throws ConfigError).
  void reset(const Eigen::Matrix3d& J0);

  /// The current estimate (insertion frame).
  const Eigen::Matrix3d& J() const noexcept { return J_; }
  /// The J the estimator started from (and returns to on reset()).
  const Eigen::Matrix3d& J0() const noexcept { return J0_; }
  /// clamped_inverse(J(), min_singular_value): the inverse for targeting.
  Eigen::Matrix3d safe_inverse(double min_singular_value = kSafeInverseMinSingularValue) const noexcept;
  EstimatorHealth health() const noexcept;
  /// The tissue's own motion as this estimator sees it (modelled = false
  /// unless it models it). Never throws, never allocates.
  virtual TissueMotionEstimate tissue_motion() const noexcept { return {}; }

  double r_eps() const noexcept { return r_eps_; }
  const EstimatorLimits& limits() const noexcept { return limits_; }
  bool has_sample() const noexcept { return has_sample_; }
  const Eigen::Vector3d& last_W() const noexcept { return sample_W_; }
  const Eigen::Vector3d& last_T() const noexcept { return sample_T_; }

  /// A copy of this estimator in its current state (allocates: not for the loop).
  virtual std::unique_ptr<JacobianEstimator> clone() const = 0;

 protected:
  /// Validates J0, r_eps and limits; throws ConfigError("<owner>.<field>: ...").
  JacobianEstimator(const char* owner, const Eigen::Matrix3d& J0, double r_eps, const EstimatorLimits& limits);
  // Copies through clone() only (no slicing through the interface).
  JacobianEstimator(const JacobianEstimator&) = default;
  JacobianEstimator& operator=(const JacobianEstimator&) = default;

  // The shared steps of every update(), inline (below) so that each
  // estimator's update compiles to one straight function.
  /// Screens a sample. Returns the final status (already counted) when the
  /// sample must not be used: kRejected (non-finite, beyond max_step_m) or
  /// kSkipped (|dW| < r_eps, compared as |dW|^2 < r_eps^2). Otherwise returns
  /// nothing and the sample is usable. Records the a-priori innovation_ =
  /// dT - J dW of finite samples.
  inline std::optional<EstimatorStatus> screen(const Eigen::Vector3d& dW, const Eigen::Vector3d& dT) noexcept;
  /// True when the candidate may become J: finite, ||J||_F <= max_norm and
  /// kappa_F <= max_condition (compared squared, no square root, no division).
  inline bool acceptable(const Eigen::Matrix3d& candidate) const noexcept;
  /// Makes candidate the new J (kUpdated) if acceptable(), else keeps the
  /// last good J (kReverted). Counts the status.
  inline EstimatorStatus commit(const Eigen::Matrix3d& candidate) noexcept;
  /// Counts a status and returns it.
  inline EstimatorStatus finish(EstimatorStatus status) noexcept;
  /// Clears the estimator-specific state (windows, covariances) on reset().
  virtual void reset_state() noexcept {}
  /// What begin_sequence() does to the estimator-specific state (nothing by default).
  virtual void begin_sequence_state() noexcept {}
  /// Extra validation of J0 for structured estimators (ALAM); throws ConfigError.
  virtual void validate_J0(const Eigen::Matrix3d& /*J0*/) const {}

  const char* owner_;
  Eigen::Matrix3d J_;
  Eigen::Matrix3d J0_;
  double r_eps_;
  EstimatorLimits limits_;
  /// dT - J dW of the last screened finite sample (a priori).
  Eigen::Vector3d innovation_ = Eigen::Vector3d::Zero();
  bool has_innovation_ = false;
  EstimatorHealth counts_;  // the counters part of health()
  Eigen::Vector3d sample_W_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d sample_T_ = Eigen::Vector3d::Zero();
  bool has_sample_ = false;

 private:
  void validate_matrix(const Eigen::Matrix3d& J0, const char* field) const;
};

namespace estimation_detail {
/// Throws ConfigError("<owner>.<field>: <reason>") unless ok (configuration time only).
void require(bool ok, const char* owner, const char* field, const char* reason);
bool positive_finite(double value) noexcept;

/// Cofactor matrix: C(i, j) = (-1)^(i+j) minor(i, j); J^-1 = C^T / det(J).
inline Eigen::Matrix3d cofactors(const Eigen::Matrix3d& a) noexcept {
  Eigen::Matrix3d c;
  c(0, 0) = a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1);
  c(0, 1) = a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2);
  c(0, 2) = a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0);
  c(1, 0) = a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2);
  c(1, 1) = a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0);
  c(1, 2) = a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1);
  c(2, 0) = a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1);
  c(2, 1) = a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2);
  c(2, 2) = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
  return c;
}
}  // namespace estimation_detail

// ------------------------------------------------------------------ inline steps of update()

inline EstimatorStatus JacobianEstimator::finish(EstimatorStatus status) noexcept {
  switch (status) {
    case EstimatorStatus::kUpdated: ++counts_.updates_applied; break;
    case EstimatorStatus::kSkipped: ++counts_.skipped; break;
    case EstimatorStatus::kRejected: ++counts_.rejected; break;
    case EstimatorStatus::kReverted: ++counts_.reverted; break;
    case EstimatorStatus::kPrimed: ++counts_.primed; break;
  }
  counts_.last_status = status;
  return status;
}

inline std::optional<EstimatorStatus> JacobianEstimator::screen(const Eigen::Vector3d& dW,
                                                                const Eigen::Vector3d& dT) noexcept {
  if (!dW.allFinite() || !dT.allFinite()) return finish(EstimatorStatus::kRejected);
  const double max_step_sq = limits_.max_step_m * limits_.max_step_m;
  const double dW_sq = dW.squaredNorm();
  // A squared norm of 1e300 overflows to +inf, which is > max_step_sq: rejected.
  if (!(dW_sq <= max_step_sq) || !(dT.squaredNorm() <= max_step_sq)) return finish(EstimatorStatus::kRejected);
  innovation_ = dT - J_ * dW;
  has_innovation_ = true;
  if (dW_sq < r_eps_ * r_eps_) return finish(EstimatorStatus::kSkipped);
  return std::nullopt;
}

inline bool JacobianEstimator::acceptable(const Eigen::Matrix3d& candidate) const noexcept {
  if (!candidate.allFinite()) return false;
  const double norm_sq = candidate.squaredNorm();
  if (!(norm_sq <= limits_.max_norm * limits_.max_norm)) return false;
  // ||J||_F <= max_norm bounds the cofactors and det: no overflow below.
  const Eigen::Matrix3d c = estimation_detail::cofactors(candidate);
  const double det = candidate.row(0).dot(c.row(0));
  // kappa_F^2 = ||J||_F^2 ||C||_F^2 / det^2 <= max_condition^2. det != 0 first:
  // a rank-1 or zero J has C = 0 and would pass 0 <= 0.
  return det != 0.0 && norm_sq * c.squaredNorm() <= limits_.max_condition * limits_.max_condition * (det * det);
}

inline EstimatorStatus JacobianEstimator::commit(const Eigen::Matrix3d& candidate) noexcept {
  if (!acceptable(candidate)) return finish(EstimatorStatus::kReverted);
  J_ = candidate;
  return finish(EstimatorStatus::kUpdated);
}

}  // namespace freewrist
