// The pieces of one control tick, each small and allocation-free:
// velocity estimation, the impedance law at W, the safety filter and the
// smooth set-point of ADJUSTMENT. The Supervisor composes them.
#pragma once

#include <cstdint>

#include <cmath>

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"

namespace freewrist {

/// Joint velocity from encoder positions: backward difference, then a
/// first-order low-pass (what a real robot without tachometers must do).
class VelocityEstimator {
 public:
  VelocityEstimator(double period_s, double cutoff_hz);
  void reset(const Eigen::Vector3d& q) noexcept;
  /// Returns the filtered velocity. dt <= 0 or non-finite input keeps the last value.
  const Eigen::Vector3d& update(const Eigen::Vector3d& q, double dt_s) noexcept;
  const Eigen::Vector3d& velocity() const noexcept { return velocity_; }
  /// The same low-pass on a velocity measured directly (a drive's report), over
  /// the same dt as the positions it is compared with. dt <= 0 or non-finite
  /// input keeps the last value.
  const Eigen::Vector3d& update_rate(const Eigen::Vector3d& qd, double dt_s) noexcept;

 private:
  // Exact discretisation of the first-order low-pass over one step of dt.
  double low_pass_gain(double dt_s) const noexcept { return 1.0 - std::exp(-cutoff_rad_s_ * dt_s); }

  double cutoff_rad_s_;
  Eigen::Vector3d q_previous_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();
  bool primed_ = false;
};

/// Cartesian PI + damping at W with anti-windup (Eq. 2, docs/control.md).
class WristImpedanceLaw {
 public:
  explicit WristImpedanceLaw(const WristImpedanceGains& gains) : gains_(gains) {}
  void reset() noexcept { integral_.setZero(); }
  /// Force at W, base frame: k_p e + k_i int(e) + k_d (v_setpoint - v_W).
  /// Damping acts on the velocity error, so a moving set-point is followed
  /// without lag (and without winding the integral up during the move).
  /// integrate = false freezes the integral (conditional integration while
  /// the output saturates).
  Eigen::Vector3d force(const Eigen::Vector3d& O_W_setpoint, const Eigen::Vector3d& O_v_W_setpoint,
                        const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_v_W, double dt_s,
                        bool integrate) noexcept;
  /// The same law given the position error e and the velocity error
  /// (v_setpoint - v_W) directly (the closed loop at T maps them from the tip).
  Eigen::Vector3d force_from_error(const Eigen::Vector3d& error, const Eigen::Vector3d& velocity_error, double dt_s,
                                   bool integrate) noexcept;
  const Eigen::Vector3d& integral() const noexcept { return integral_; }
  const WristImpedanceGains& gains() const noexcept { return gains_; }

 private:
  WristImpedanceGains gains_;
  Eigen::Vector3d integral_ = Eigen::Vector3d::Zero();  // integral of e_W, m s
};

enum class SafetyFilterStatus : int {
  kOk = 0,
  kLimited = 1,    // saturated or rate-limited: the output is safe but differs from the law
  kNonFinite = 2,  // the law produced NaN or Inf: the output is zero torque
};

/// Runs after every law: non-finite -> zero and a fault, per-joint
/// saturation, per-joint rate limit. The output is always finite and within limits.
class SafetyFilter {
 public:
  SafetyFilter(const Eigen::Vector3d& torque_limit_nm, const Eigen::Vector3d& torque_rate_limit_nm_s);
  /// Sets the torque the rate limit starts from (e.g. gravity when the brakes open).
  void reset(const Eigen::Vector3d& tau_previous) noexcept;
  SafetyFilterStatus filter(const Eigen::Vector3d& tau_requested, double dt_s, Eigen::Vector3d& tau_out) noexcept;
  /// Per joint: did the last call saturate or rate-limit it?
  const Eigen::Matrix<bool, 3, 1>& limited_joints() const noexcept { return limited_; }
  const Eigen::Vector3d& torque_limit() const noexcept { return torque_limit_; }

 private:
  Eigen::Vector3d torque_limit_;
  Eigen::Vector3d torque_rate_limit_;
  Eigen::Vector3d tau_previous_ = Eigen::Vector3d::Zero();
  Eigen::Matrix<bool, 3, 1> limited_ = Eigen::Matrix<bool, 3, 1>::Constant(false);
};

/// A set-point of W that tracks its goal with bounded speed and acceleration:
/// a straight line for a fixed goal, landing on it (within 0.1 um, then
/// exactly) with an overshoot below 10 nm. The goal may move during a move
/// (the open-loop tip law re-evaluates it as J updates).
class SetpointGenerator {
 public:
  explicit SetpointGenerator(const SetpointLimits& limits) : limits_(limits) {}
  void reset(const Eigen::Vector3d& O_position) noexcept;
  /// Rejects (returns false) a non-finite goal, keeping the current one.
  bool set_goal(const Eigen::Vector3d& O_goal) noexcept;
  const Eigen::Vector3d& step(double dt_s) noexcept;
  const Eigen::Vector3d& position() const noexcept { return position_; }
  const Eigen::Vector3d& velocity() const noexcept { return velocity_; }
  const Eigen::Vector3d& goal() const noexcept { return goal_; }
  bool arrived() const noexcept;

 private:
  SetpointLimits limits_;
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d goal_ = Eigen::Vector3d::Zero();
};

}  // namespace freewrist
