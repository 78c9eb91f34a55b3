#include "freewrist/control/safety_monitor.hpp"

#include <cmath>

namespace freewrist {

SafetyMonitor::SafetyMonitor(const ApolloModel& model, const ControllerConfig& config)
    : period_s_(config.period_s),
      watchdog_(config.watchdog),
      monitor_(config.monitor),
      drive_velocity_(config.period_s, config.velocity_filter_cutoff_hz) {
  for (int j = 0; j < kNumJoints; ++j) velocity_max_rad_s_(j) = model.joint_limits[j].velocity_max_rad_s;
}

void SafetyMonitor::start(const JointState& state) noexcept {
  drive_velocity_.reset(Eigen::Vector3d::Zero());
  velocity_mismatch_ticks_ = 0;
  overruns_in_a_row_ = 0;
  trust(state);
}

FaultCause SafetyMonitor::check_timing(double t_s, double dt_s) noexcept {
  const bool overrun = dt_s > period_s_ * (1.0 + watchdog_.overrun_tolerance);
  overruns_in_a_row_ = overrun ? overruns_in_a_row_ + 1 : 0;
  overruns_ += overrun ? 1 : 0;
  if (!std::isfinite(t_s) || !(dt_s > 0.0)) return FaultCause::kClockNotMonotonic;
  if (dt_s > watchdog_.max_tick_interval_periods * period_s_ ||
      overruns_in_a_row_ >= watchdog_.max_consecutive_overruns)
    return FaultCause::kWatchdog;
  return FaultCause::kNone;
}

FaultCause SafetyMonitor::check_reading(const JointState& state, double dt_s) const noexcept {
  if (!has_trusted_) return FaultCause::kNone;
  const double margin = monitor_.encoder_jump_margin_rad;
  for (int j = 0; j < kNumJoints; ++j) {
    const double now = j < kNumActiveJoints ? state.q_active(j) : state.q_passive(j - kNumActiveJoints);
    const double bound = velocity_max_rad_s_(j) * dt_s + margin;
    if (!(std::abs(now - q_trusted_(j)) <= bound)) return FaultCause::kEncoderJump;
  }
  return FaultCause::kNone;
}

void SafetyMonitor::trust(const JointState& state) noexcept {
  q_trusted_ << state.q_active, state.q_passive;
  has_trusted_ = true;
}

FaultCause SafetyMonitor::check_velocities(const Eigen::Vector3d& qd_filtered, const Eigen::Vector3d& qd_drive,
                                           double dt_s) noexcept {
  FaultCause cause = FaultCause::kNone;
  for (int i = 0; i < kNumActiveJoints; ++i)
    if (std::abs(qd_filtered(i)) > velocity_max_rad_s_(i) * monitor_.velocity_limit_scale)
      cause = FaultCause::kVelocityLimit;
  // The drives' own velocity, filtered alike (its position integrates like a
  // filtered derivative), must agree with the position readings.
  const Eigen::Vector3d& drive = drive_velocity_.update_rate(qd_drive, dt_s);
  const bool mismatch = monitor_.velocity_mismatch_limit_rad_s > 0.0 &&
                        (drive - qd_filtered).cwiseAbs().maxCoeff() > monitor_.velocity_mismatch_limit_rad_s;
  velocity_mismatch_ticks_ = mismatch ? velocity_mismatch_ticks_ + 1 : 0;
  if (cause == FaultCause::kNone && velocity_mismatch_ticks_ > monitor_.velocity_mismatch_ticks)
    cause = FaultCause::kEncoderMismatch;
  return cause;
}

FaultCause SafetyMonitor::check_following(const Eigen::Vector3d& O_W_setpoint,
                                          const Eigen::Vector3d& O_W) const noexcept {
  return (O_W_setpoint - O_W).norm() <= monitor_.following_error_limit_m ? FaultCause::kNone
                                                                          : FaultCause::kFollowingError;
}

bool SafetyMonitor::brakes_must_be_held(bool engaged) noexcept {
  if (engaged) {
    brake_wait_ticks_ = 0;
    return false;
  }
  if (++brake_wait_ticks_ > monitor_.brake_engage_timeout_ticks) brake_failure_ = true;
  return true;
}

Eigen::Vector3d SafetyMonitor::hold_torque(const Eigen::Vector3d& gravity_torque, const Eigen::Vector3d& qd_filtered,
                                           bool fresh) const noexcept {
  Eigen::Vector3d tau = gravity_torque;
  if (fresh) tau -= monitor_.brake_wait_damping_nm_s_rad * qd_filtered;
  return tau;
}

}  // namespace freewrist
