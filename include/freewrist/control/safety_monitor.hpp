// What the supervisor watches on every tick, apart from the laws: the tick
// watchdog, the readings (encoder jumps), the joint velocities (speed limit,
// agreement with the drives' own velocity), the following error of W, and
// the brakes while they are asked to engage. Each check returns the
// FaultCause it detects (kNone when all is well); the supervisor latches it.
// A new monitor is a config field in MonitorConfig, a FaultCause (modes.hpp)
// and a check here. Every call allocates nothing and throws nothing.
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/control/laws.hpp"
#include "freewrist/control/modes.hpp"
#include "freewrist/hal/joint_backend.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

class SafetyMonitor {
 public:
  /// The model gives the joints' speed limits. The config is validated by its owner.
  SafetyMonitor(const ApolloModel& model, const ControllerConfig& config);

  /// At enable(): `state` is the first trusted reading; the overrun and
  /// mismatch counts start again.
  void start(const JointState& state) noexcept;

  // ---- the tick watchdog --------------------------------------------------------
  /// dt_s since the previous tick: kClockNotMonotonic for a non-finite t_s
  /// or dt_s <= 0, kWatchdog for a tick later than max_tick_interval_periods
  /// or the max_consecutive_overruns-th overrun in a row. Counts overruns.
  FaultCause check_timing(double t_s, double dt_s) noexcept;
  std::uint64_t overruns() const noexcept { return overruns_; }

  // ---- the readings -------------------------------------------------------------
  /// kEncoderJump when a joint moved further than v_max dt + margin since the
  /// last trusted reading (a glitch: a dropped line, a wrap, a loose connector).
  FaultCause check_reading(const JointState& state, double dt_s) const noexcept;
  /// The reading is trusted: the next jump check measures from it.
  void trust(const JointState& state) noexcept;

  // ---- the velocities (a fresh reading, not in FAULT) ----------------------------
  /// kVelocityLimit for a motorised joint's filtered speed beyond its limit;
  /// kEncoderMismatch when the position readings' velocity disagreed with
  /// the drives' own (low-passed alike, over the same dt) for longer than
  /// velocity_mismatch_ticks. Filters the drives' velocity on every call.
  FaultCause check_velocities(const Eigen::Vector3d& qd_filtered, const Eigen::Vector3d& qd_drive,
                              double dt_s) noexcept;

  // ---- the following error (LOCKED, ADJUSTMENT) ----------------------------------
  /// kFollowingError when W is further than following_error_limit_m from its
  /// set-point (blocked, stalled, or a badly wrong model).
  FaultCause check_following(const Eigen::Vector3d& O_W_setpoint, const Eigen::Vector3d& O_W) const noexcept;

  // ---- the brakes while they are asked to engage ---------------------------------
  /// One tick of the safe output with the brakes asked on. Engaged: nothing
  /// to hold (returns false). Not engaged: counts the wait (brake_failure()
  /// once beyond brake_engage_timeout_ticks) and returns true: the motors must
  /// hold the arm with hold_torque().
  bool brakes_must_be_held(bool engaged) noexcept;
  /// Gravity compensation of the last trusted reading, plus joint damping on
  /// a fresh one, while the brakes do not hold.
  Eigen::Vector3d hold_torque(const Eigen::Vector3d& gravity_torque, const Eigen::Vector3d& qd_filtered,
                              bool fresh) const noexcept;
  /// The brakes were asked to engage and did not report engaged (in time).
  void report_brake_failure() noexcept { brake_failure_ = true; }
  bool brake_failure() const noexcept { return brake_failure_; }
  /// recover(): the brakes were checked engaged.
  void clear_brake_failure() noexcept {
    brake_failure_ = false;
    brake_wait_ticks_ = 0;
  }

 private:
  Eigen::Matrix<double, kNumJoints, 1> velocity_max_rad_s_;
  double period_s_;
  WatchdogConfig watchdog_;
  MonitorConfig monitor_;
  VelocityEstimator drive_velocity_;  // the drives' reported velocity, filtered like the readings'
  Eigen::Matrix<double, kNumJoints, 1> q_trusted_ = Eigen::Matrix<double, kNumJoints, 1>::Zero();
  bool has_trusted_ = false;
  int overruns_in_a_row_ = 0;
  std::uint64_t overruns_ = 0;
  int velocity_mismatch_ticks_ = 0;
  int brake_wait_ticks_ = 0;
  bool brake_failure_ = false;
};

}  // namespace freewrist
