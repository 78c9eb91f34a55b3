// Fulcrum (trocar) estimator (beyond the paper; the least-squares pivot of
// Dong & Morel 2016, the usual baseline of the literature).
//
// Each sample gives the probe axis as a line through W_k along
// u_k = (T_k - W_k) / ||T_k - W_k||. The pivot p is the point nearest to the
// last n lines (window) in the least-squares sense:
//   A = sum_k (I - u_k u_k^T),   b = sum_k (I - u_k u_k^T) W_k,   A p = b.
// J is then the lever arm of that point for the current sample. With the
// probe through a fixed pivot, T = W + L u and u = (p - W) / ||p - W||, so
//   dT = dW + L du,   du = -(I - u u^T) dW / d     (d = u^T (p - W))
//   J  = u u^T + (1 - L / d) (I - u u^T).
// In the insertion frame (u = y) this is diag(-(L - d) / d, 1, -(L - d) / d):
// the classical lever arm; d -> infinity (parallel axes) gives J = I (free
// space). L = ||T - W|| is measured on each sample.
//
// Statuses: a line enters the window for every sample with ||dW|| >= r_eps
// (and the priming sample); SKIPPED when the window's axes do not spread
// enough to locate a point (smallest eigenvalue of A below n sin^2(min_spread),
// i.e. the axes stay within about min_spread of one direction); REVERTED
// when the pivot is not in front of W (d <= 0) or the lever-arm J fails the
// guard (e.g. a pivot at the tip): J and the pivot keep their last good
// values, the window still advances (data stays data).
//
// update(dW, dT) integrates the deltas from the nominal pose of the insertion
// frame at its reference instant, W = 0 and T = (0, probe_length, 0); prefer
// update_absolute(W, T), which needs no such assumption.
#pragma once

#include <vector>

#include "freewrist/estimation/estimator.hpp"
#include "freewrist/angles.hpp"

namespace freewrist {

class FulcrumEstimator final : public JacobianEstimator {
 public:
  static constexpr int kMaxWindow = 10000;
  /// A probe shorter than this (W and T nearly equal) gives no axis: rejected.
  static constexpr double kMinProbeLengthM = 1e-3;

  /// window in [2, kMaxWindow]; min_spread_rad in (0, pi/4]; probe_length_m > 0.
  static constexpr int kDefaultWindow = 50;
  static constexpr double kDefaultMinSpreadRad = degrees_to_radians(0.5);
  explicit FulcrumEstimator(const Eigen::Matrix3d& J0, int window = kDefaultWindow, double r_eps = kDefaultREps,
                            double min_spread_rad = kDefaultMinSpreadRad,
                            double probe_length_m = 0.25, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "fulcrum"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  EstimatorStatus update_absolute(const Eigen::Vector3d& I_W, const Eigen::Vector3d& I_T) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;

  int window() const noexcept { return window_; }
  int window_fill() const noexcept { return fill_; }
  double min_spread_rad() const noexcept { return min_spread_rad_; }
  double probe_length_m() const noexcept { return probe_length_m_; }
  /// True once a pivot has been fitted and accepted.
  bool has_pivot() const noexcept { return has_pivot_; }
  /// The last accepted pivot point (insertion-frame coordinates; NaN before any).
  const Eigen::Vector3d& pivot() const noexcept { return pivot_; }
  /// Angular spread of the window at the last fit, asin(sqrt(lambda_min(A) / n)) (rad).
  double spread_rad() const noexcept { return spread_rad_; }

  /// The lever-arm J of a pivot for a probe from W to T (see above); NaN
  /// matrix when the probe is degenerate.
  static Eigen::Matrix3d lever_arm_jacobian(const Eigen::Vector3d& W, const Eigen::Vector3d& T,
                                            const Eigen::Vector3d& pivot) noexcept;

 protected:
  void reset_state() noexcept override;

 private:
  struct Line {
    Eigen::Vector3d point;
    Eigen::Vector3d direction;  // unit
  };
  void push_line(const Eigen::Vector3d& W, const Eigen::Vector3d& T) noexcept;
  EstimatorStatus prime(const Eigen::Vector3d& W, const Eigen::Vector3d& T) noexcept;
  EstimatorStatus measure(const Eigen::Vector3d& W, const Eigen::Vector3d& T, const Eigen::Vector3d& dW,
                          const Eigen::Vector3d& dT) noexcept;

  int window_;
  double min_spread_rad_;
  double min_spread_sin_sq_;
  double probe_length_m_;
  std::vector<Line> ring_;  // sized once: window_ entries
  int head_ = 0;
  int fill_ = 0;
  Eigen::Vector3d pivot_;
  bool has_pivot_ = false;
  double spread_rad_ = 0.0;
};

}  // namespace freewrist
