#include "freewrist/control/laws.hpp"
#include "freewrist/angles.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

constexpr double kLandingToleranceM = 1e-7;

void require(bool ok, const char* owner, const char* field, const char* reason) {
  if (!ok) throw ConfigError(std::string(owner) + "." + field + ": " + reason);
}

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }
bool nonnegative_finite(double v) { return std::isfinite(v) && v >= 0.0; }

}  // namespace

// ------------------------------------------------------------------ configuration

void WristImpedanceGains::validate(const char* owner) const {
  require(nonnegative_finite(stiffness_n_m), owner, "stiffness_n_m", "must be finite and >= 0");
  require(nonnegative_finite(integral_gain_n_m_s), owner, "integral_gain_n_m_s", "must be finite and >= 0");
  require(nonnegative_finite(damping_n_s_m), owner, "damping_n_s_m", "must be finite and >= 0");
  require(nonnegative_finite(integral_force_limit_n), owner, "integral_force_limit_n", "must be finite and >= 0");
  require(!(integral_gain_n_m_s > 0.0 && damping_n_s_m == 0.0), owner, "damping_n_s_m",
          "must be > 0 when integral_gain_n_m_s > 0 (a PI on position around a mass is not stable)");
}

void MonitorConfig::validate(const char* owner) const {
  require(nonnegative_finite(encoder_jump_margin_rad), owner, "encoder_jump_margin_rad", "must be finite and >= 0");
  require(positive_finite(following_error_limit_m), owner, "following_error_limit_m", "must be finite and > 0");
  require(positive_finite(velocity_limit_scale), owner, "velocity_limit_scale", "must be finite and > 0");
  require(nonnegative_finite(velocity_mismatch_limit_rad_s), owner, "velocity_mismatch_limit_rad_s",
          "must be finite and >= 0");
  require(velocity_mismatch_ticks >= 1, owner, "velocity_mismatch_ticks", "must be >= 1");
  require(brake_engage_timeout_ticks >= 1, owner, "brake_engage_timeout_ticks", "must be >= 1");
  require(nonnegative_finite(brake_wait_damping_nm_s_rad), owner, "brake_wait_damping_nm_s_rad",
          "must be finite and >= 0");
}

void WatchdogConfig::validate(const char* owner) const {
  require(std::isfinite(max_tick_interval_periods) && max_tick_interval_periods > 1.0, owner,
          "max_tick_interval_periods", "must be finite and > 1");
  require(std::isfinite(overrun_tolerance) && overrun_tolerance > 0.0, owner, "overrun_tolerance",
          "must be finite and > 0");
  require(max_consecutive_overruns >= 1, owner, "max_consecutive_overruns", "must be >= 1");
}

void SetpointLimits::validate(const char* owner) const {
  require(positive_finite(max_speed_m_s) && max_speed_m_s <= 0.2, owner, "max_speed_m_s", "must be in (0, 0.2] m/s");
  require(positive_finite(max_acceleration_m_s2) && max_acceleration_m_s2 <= 2.0, owner, "max_acceleration_m_s2",
          "must be in (0, 2] m/s^2");
}

void ControllerConfig::validate() const {
  require(positive_finite(period_s) && period_s <= 0.01, "ControllerConfig", "period_s", "must be in (0, 0.01] s");
  impedance.validate("ControllerConfig.impedance");
  require(nonnegative_finite(free_damping_n_s_m), "ControllerConfig", "free_damping_n_s_m", "must be finite and >= 0");
  require(positive_finite(velocity_filter_cutoff_hz) && velocity_filter_cutoff_hz < 0.5 / period_s,
          "ControllerConfig", "velocity_filter_cutoff_hz", "must be > 0 and below the Nyquist frequency");
  require(torque_rate_limit_nm_s.allFinite() && torque_rate_limit_nm_s.minCoeff() > 0.0, "ControllerConfig",
          "torque_rate_limit_nm_s", "must be finite and > 0");
  require(positive_finite(torque_limit_scale) && torque_limit_scale <= 1.0, "ControllerConfig", "torque_limit_scale",
          "must be in (0, 1]");
  adjustment.validate("ControllerConfig.adjustment");
  targeting.validate("ControllerConfig.targeting");
  watchdog.validate("ControllerConfig.watchdog");
  monitor.validate("ControllerConfig.monitor");
  require(flight_recorder_ticks >= 1 && flight_recorder_ticks <= 1000000, "ControllerConfig", "flight_recorder_ticks",
          "must be in [1, 1e6]");
}

// ------------------------------------------------------------------ velocity estimation

VelocityEstimator::VelocityEstimator(double period_s, double cutoff_hz)
    : cutoff_rad_s_(2.0 * kPi * cutoff_hz) {
  require(positive_finite(period_s), "VelocityEstimator", "period_s", "must be finite and > 0");
  require(positive_finite(cutoff_hz), "VelocityEstimator", "cutoff_hz", "must be finite and > 0");
}

void VelocityEstimator::reset(const Eigen::Vector3d& q) noexcept {
  q_previous_ = q;
  velocity_.setZero();
  primed_ = q.allFinite();
}

const Eigen::Vector3d& VelocityEstimator::update(const Eigen::Vector3d& q, double dt_s) noexcept {
  if (!q.allFinite() || !(dt_s > 0.0) || !std::isfinite(dt_s)) return velocity_;
  if (!primed_) {
    reset(q);
    return velocity_;
  }
  const Eigen::Vector3d raw = (q - q_previous_) / dt_s;
  velocity_ += low_pass_gain(dt_s) * (raw - velocity_);
  q_previous_ = q;
  return velocity_;
}

const Eigen::Vector3d& VelocityEstimator::update_rate(const Eigen::Vector3d& qd, double dt_s) noexcept {
  if (!qd.allFinite() || !(dt_s > 0.0) || !std::isfinite(dt_s)) return velocity_;
  velocity_ += low_pass_gain(dt_s) * (qd - velocity_);
  return velocity_;
}

// ------------------------------------------------------------------ impedance at W

Eigen::Vector3d WristImpedanceLaw::force(const Eigen::Vector3d& O_W_setpoint, const Eigen::Vector3d& O_v_W_setpoint,
                                         const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_v_W, double dt_s,
                                         bool integrate) noexcept {
  return force_from_error(O_W_setpoint - O_W, O_v_W_setpoint - O_v_W, dt_s, integrate);
}

Eigen::Vector3d WristImpedanceLaw::force_from_error(const Eigen::Vector3d& error, const Eigen::Vector3d& velocity_error,
                                                    double dt_s, bool integrate) noexcept {
  if (integrate && gains_.integral_gain_n_m_s > 0.0) {
    const double bound = gains_.integral_force_limit_n / gains_.integral_gain_n_m_s;
    integral_ = (integral_ + error * dt_s).cwiseMax(-bound).cwiseMin(bound);
  }
  return gains_.stiffness_n_m * error + gains_.integral_gain_n_m_s * integral_ + gains_.damping_n_s_m * velocity_error;
}

// ------------------------------------------------------------------ safety filter

SafetyFilter::SafetyFilter(const Eigen::Vector3d& torque_limit_nm, const Eigen::Vector3d& torque_rate_limit_nm_s)
    : torque_limit_(torque_limit_nm), torque_rate_limit_(torque_rate_limit_nm_s) {
  require(torque_limit_.allFinite() && torque_limit_.minCoeff() > 0.0, "SafetyFilter", "torque_limit_nm",
          "must be finite and > 0");
  require(torque_rate_limit_.allFinite() && torque_rate_limit_.minCoeff() > 0.0, "SafetyFilter",
          "torque_rate_limit_nm_s", "must be finite and > 0");
}

void SafetyFilter::reset(const Eigen::Vector3d& tau_previous) noexcept {
  tau_previous_.setZero();
  if (tau_previous.allFinite()) tau_previous_ = tau_previous.cwiseMax(-torque_limit_).cwiseMin(torque_limit_);
  limited_.setConstant(false);
}

SafetyFilterStatus SafetyFilter::filter(const Eigen::Vector3d& tau_requested, double dt_s,
                                        Eigen::Vector3d& tau_out) noexcept {
  if (!tau_requested.allFinite() || !std::isfinite(dt_s)) {
    tau_out.setZero();
    tau_previous_.setZero();
    limited_.setConstant(true);
    return SafetyFilterStatus::kNonFinite;
  }
  const double dt = dt_s > 0.0 ? dt_s : 0.0;
  bool any = false;
  for (int i = 0; i < 3; ++i) {
    const double step = torque_rate_limit_(i) * dt;
    const double rate_limited =
        std::max(tau_previous_(i) - step, std::min(tau_previous_(i) + step, tau_requested(i)));
    const double saturated = std::max(-torque_limit_(i), std::min(torque_limit_(i), rate_limited));
    limited_(i) = saturated != tau_requested(i);
    any = any || limited_(i);
    tau_out(i) = saturated;
  }
  tau_previous_ = tau_out;
  return any ? SafetyFilterStatus::kLimited : SafetyFilterStatus::kOk;
}

// ------------------------------------------------------------------ set-point generator

void SetpointGenerator::reset(const Eigen::Vector3d& O_position) noexcept {
  position_ = O_position;
  goal_ = O_position;
  velocity_.setZero();
}

bool SetpointGenerator::set_goal(const Eigen::Vector3d& O_goal) noexcept {
  if (!O_goal.allFinite()) return false;
  goal_ = O_goal;
  return true;
}

bool SetpointGenerator::arrived() const noexcept {
  return (goal_ - position_).norm() < 1e-9 && velocity_.norm() < 1e-9;
}

const Eigen::Vector3d& SetpointGenerator::step(double dt_s) noexcept {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) return position_;
  const Eigen::Vector3d to_goal = goal_ - position_;
  const double distance = to_goal.norm();
  const double a_max = limits_.max_acceleration_m_s2;
  const double dv_max = a_max * dt_s;
  if (distance <= kLandingToleranceM && velocity_.norm() <= dv_max) {
    // Within a tenth of a micrometre and slow enough to stop in one step: land.
    position_ = goal_;
    velocity_.setZero();
    return position_;
  }
  // Desired speed toward the goal: the speed limit, the largest speed from
  // which n steps of deceleration a_max dt stop within the distance
  // (a dt^2 n (n + 1) / 2 <= d, the discrete form of sqrt(2 a d)), and no
  // more than the distance in one step.
  Eigen::Vector3d v_desired = Eigen::Vector3d::Zero();
  if (distance > 0.0) {
    const double v_stop = std::sqrt(0.25 * dv_max * dv_max + 2.0 * a_max * distance) - 0.5 * dv_max;
    const double speed = std::min({limits_.max_speed_m_s, v_stop, distance / dt_s});
    v_desired = to_goal * (speed / distance);
  }
  // Bounded acceleration toward that velocity.
  Eigen::Vector3d dv = v_desired - velocity_;
  const double dv_norm = dv.norm();
  if (dv_norm > dv_max) dv *= dv_max / dv_norm;
  velocity_ += dv;
  position_ += velocity_ * dt_s;
  return position_;
}

}  // namespace freewrist
