#include "freewrist/control/supervisor.hpp"

#include <cmath>

namespace freewrist {
namespace {

Eigen::Vector3d motor_torque_limits(const ApolloModel& model, double scale) {
  Eigen::Vector3d limit;
  for (int i = 0; i < kNumActiveJoints; ++i) limit(i) = model.joint_limits[i].torque_max_nm * scale;
  return limit;
}

const ControllerConfig& validated(const ControllerConfig& config) {
  config.validate();
  return config;
}

}  // namespace

const char* to_string(Mode mode) {
  switch (mode) {
    case Mode::kDisabled: return "DISABLED";
    case Mode::kFree: return "FREE";
    case Mode::kLocked: return "LOCKED";
    case Mode::kAdjustment: return "ADJUSTMENT";
    case Mode::kFault: return "FAULT";
  }
  return "UNKNOWN";
}

const char* to_string(FaultCause cause) {
  switch (cause) {
    case FaultCause::kNone: return "none";
    case FaultCause::kBackendReadError: return "backend_read_error";
    case FaultCause::kBackendWriteError: return "backend_write_error";
    case FaultCause::kNonFiniteState: return "non_finite_state";
    case FaultCause::kNonFiniteCommand: return "non_finite_command";
    case FaultCause::kClockNotMonotonic: return "clock_not_monotonic";
  }
  return "unknown";
}

const char* to_string(CommandStatus status) {
  switch (status) {
    case CommandStatus::kAccepted: return "accepted";
    case CommandStatus::kRejectedInFault: return "rejected_in_fault";
    case CommandStatus::kRejectedDisabled: return "rejected_disabled";
    case CommandStatus::kRejectedInvalid: return "rejected_invalid";
    case CommandStatus::kBackendError: return "backend_error";
  }
  return "unknown";
}

const char* to_string(TickStatus status) {
  switch (status) {
    case TickStatus::kOk: return "ok";
    case TickStatus::kLimited: return "limited";
    case TickStatus::kDisabled: return "disabled";
    case TickStatus::kFault: return "fault";
  }
  return "unknown";
}

Supervisor::Supervisor(JointBackend& backend, const ApolloModel& controller_model, const ControllerConfig& config)
    : backend_(backend),
      config_(validated(config)),
      kinematics_(controller_model),
      velocity_(config_.period_s, config_.velocity_filter_cutoff_hz),
      impedance_(config_.impedance),
      safety_(motor_torque_limits(kinematics_.model(), config_.torque_limit_scale), config_.torque_rate_limit_nm_s),
      setpoint_(config_.adjustment) {}

bool Supervisor::state_is_finite() const noexcept {
  return std::isfinite(state_.stamp_s) && state_.q_active.allFinite() && state_.qd_active.allFinite() &&
         state_.tau_active.allFinite() && state_.q_passive.allFinite();
}

void Supervisor::update_kinematics() noexcept {
  record_.q_active = state_.q_active;
  record_.q_passive = state_.q_passive;
  record_.O_W = kinematics_.wrist_position(state_.q_active);
  Vector6d joints;
  joints << state_.q_active, state_.q_passive;
  record_.O_T = kinematics_.tip_position(joints);
  J_W_ = kinematics_.wrist_jacobian(state_.q_active);
  tau_gravity_ = kinematics_.gravity_torque(state_.q_active);
}

void Supervisor::capture_lock() noexcept {
  O_W_locked_ = record_.O_W;
  impedance_.reset();
  setpoint_.reset(record_.O_W);
}

CommandStatus Supervisor::enable(double t_s) {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ != Mode::kDisabled) return CommandStatus::kAccepted;
  if (backend_.lifecycle_state() == LifecycleState::kUnconfigured && backend_.configure() != HalStatus::kOk)
    return CommandStatus::kBackendError;
  if (backend_.activate() != HalStatus::kOk) return CommandStatus::kBackendError;
  if (backend_.read(t_s, state_) != HalStatus::kOk || !state_is_finite()) {
    backend_.deactivate();
    return CommandStatus::kBackendError;
  }
  update_kinematics();
  velocity_.reset(state_.q_active);
  // Preload the motors with gravity before the brakes open, so the rate
  // limiter does not start from zero and let the arm sag.
  safety_.reset(tau_gravity_);
  JointCommand preload;
  preload.tau_active = tau_gravity_.cwiseMax(-safety_.torque_limit()).cwiseMin(safety_.torque_limit());
  if (backend_.write(t_s, preload) != HalStatus::kOk || backend_.set_brakes(false) != HalStatus::kOk) {
    backend_.set_brakes(true);
    backend_.deactivate();
    return CommandStatus::kBackendError;
  }
  t_last_ = t_s;
  has_last_t_ = true;
  limited_last_tick_ = false;
  capture_lock();
  mode_ = Mode::kLocked;
  record_.mode = mode_;
  record_.O_W_setpoint = O_W_locked_;
  record_.tau_command = preload.tau_active;
  return CommandStatus::kAccepted;
}

CommandStatus Supervisor::disable() {
  backend_.set_brakes(true);
  if (backend_.lifecycle_state() == LifecycleState::kActive) {
    JointCommand zero;
    backend_.write(t_last_, zero);
    backend_.deactivate();
  }
  if (mode_ != Mode::kFault) mode_ = Mode::kDisabled;
  return mode_ == Mode::kFault ? CommandStatus::kRejectedInFault : CommandStatus::kAccepted;
}

CommandStatus Supervisor::request_mode(Mode mode) {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  switch (mode) {
    case Mode::kLocked:
      capture_lock();
      break;
    case Mode::kFree:
      impedance_.reset();
      break;
    case Mode::kAdjustment:
      // Start from where W is (bumpless), integral cleared.
      impedance_.reset();
      setpoint_.reset(record_.O_W);
      break;
    default:
      return CommandStatus::kRejectedInvalid;
  }
  mode_ = mode;
  return CommandStatus::kAccepted;
}

CommandStatus Supervisor::set_wrist_goal(const Eigen::Vector3d& O_W_goal) {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  if (mode_ != Mode::kAdjustment) return CommandStatus::kRejectedInvalid;
  return setpoint_.set_goal(O_W_goal) ? CommandStatus::kAccepted : CommandStatus::kRejectedInvalid;
}

CommandStatus Supervisor::recover(double t_s) {
  if (mode_ != Mode::kFault) return CommandStatus::kAccepted;
  if (backend_.lifecycle_state() == LifecycleState::kError && backend_.recover() != HalStatus::kOk)
    return CommandStatus::kBackendError;
  // Re-check: the backend must read a finite state before we leave FAULT.
  if (backend_.read(t_s, state_) != HalStatus::kOk || !state_is_finite()) {
    backend_.signal_error();
    return CommandStatus::kBackendError;
  }
  update_kinematics();
  backend_.set_brakes(true);
  if (backend_.lifecycle_state() == LifecycleState::kActive) backend_.deactivate();
  mode_ = Mode::kDisabled;
  fault_ = FaultCause::kNone;
  has_last_t_ = false;
  return CommandStatus::kAccepted;
}

void Supervisor::write_safe_output(double t_s) noexcept {
  backend_.set_brakes(true);
  record_.tau_requested.setZero();
  record_.tau_command.setZero();
  record_.O_force_at_W.setZero();
  if (backend_.lifecycle_state() == LifecycleState::kActive) {
    JointCommand zero;
    backend_.write(t_s, zero);
  }
}

void Supervisor::latch_fault(FaultCause cause) noexcept {
  if (mode_ != Mode::kFault) fault_ = cause;  // keep the first cause
  mode_ = Mode::kFault;
}

TickStatus Supervisor::tick(double t_s) noexcept {
  ++tick_count_;
  record_.t_s = t_s;
  const double dt = has_last_t_ ? t_s - t_last_ : config_.period_s;

  if (mode_ == Mode::kDisabled) {
    // Readable when inactive: keep monitoring, command nothing.
    if (backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite()) update_kinematics();
    record_.mode = mode_;
    record_.status = TickStatus::kDisabled;
    record_.tau_requested.setZero();
    record_.tau_command.setZero();
    return TickStatus::kDisabled;
  }

  if (mode_ != Mode::kFault) {
    if (!std::isfinite(t_s) || !(dt > 0.0)) {
      latch_fault(FaultCause::kClockNotMonotonic);
    } else if (backend_.read(t_s, state_) != HalStatus::kOk) {
      latch_fault(FaultCause::kBackendReadError);
    } else if (!state_is_finite()) {
      latch_fault(FaultCause::kNonFiniteState);
    }
  } else if (backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite()) {
    update_kinematics();  // keep monitoring in FAULT
  }

  if (mode_ == Mode::kFault) {
    write_safe_output(t_s);
    record_.mode = mode_;
    record_.fault = fault_;
    record_.status = TickStatus::kFault;
    return TickStatus::kFault;
  }

  t_last_ = t_s;
  has_last_t_ = true;
  update_kinematics();
  record_.qd_filtered = velocity_.update(state_.q_active, dt);
  const Eigen::Vector3d O_v_W = J_W_ * record_.qd_filtered;

  Eigen::Vector3d O_force = Eigen::Vector3d::Zero();
  const bool integrate = !limited_last_tick_;
  switch (mode_) {
    case Mode::kFree:
      record_.O_W_setpoint = record_.O_W;
      O_force = -config_.free_damping_n_s_m * O_v_W;
      break;
    case Mode::kLocked:
      record_.O_W_setpoint = O_W_locked_;
      O_force = impedance_.force(O_W_locked_, Eigen::Vector3d::Zero(), record_.O_W, O_v_W, dt, integrate);
      break;
    case Mode::kAdjustment:
      record_.O_W_setpoint = setpoint_.step(dt);
      O_force = impedance_.force(record_.O_W_setpoint, setpoint_.velocity(), record_.O_W, O_v_W, dt, integrate);
      break;
    default:
      break;
  }
  record_.O_force_at_W = O_force;
  record_.tau_requested = tau_gravity_ + J_W_.transpose() * O_force;

  const SafetyFilterStatus filtered = safety_.filter(record_.tau_requested, dt, record_.tau_command);
  limited_last_tick_ = filtered != SafetyFilterStatus::kOk;
  TickStatus status = limited_last_tick_ ? TickStatus::kLimited : TickStatus::kOk;
  if (filtered == SafetyFilterStatus::kNonFinite) {
    latch_fault(FaultCause::kNonFiniteCommand);
  } else {
    JointCommand command;
    command.tau_active = record_.tau_command;
    if (backend_.write(t_s, command) != HalStatus::kOk) latch_fault(FaultCause::kBackendWriteError);
  }
  if (mode_ == Mode::kFault) {
    write_safe_output(t_s);
    status = TickStatus::kFault;
  }
  record_.mode = mode_;
  record_.fault = fault_;
  record_.status = status;
  return status;
}

}  // namespace freewrist
