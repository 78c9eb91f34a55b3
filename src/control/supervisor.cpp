#include "freewrist/control/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "freewrist/linalg.hpp"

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

/// A lifecycle step of the backend (configure, activate, deactivate,
/// recover). Its hooks may throw (a driver, a bus): a hook that throws has
/// failed, and the backend goes to ERROR as for a hook that returns false.
HalStatus lifecycle_step(JointBackend& backend, HalStatus (JointBackend::*step)()) noexcept {
  try {
    return (backend.*step)();
  } catch (...) {
    backend.signal_error();
    return HalStatus::kError;
  }
}

}  // namespace

Supervisor::Supervisor(JointBackend& backend, const ApolloModel& controller_model, const ControllerConfig& config)
    : backend_(backend),
      config_(validated(config)),
      kinematics_(controller_model),
      velocity_(config_.period_s, config_.velocity_filter_cutoff_hz),
      impedance_(config_.impedance),
      safety_(motor_torque_limits(kinematics_.model(), config_.torque_limit_scale), config_.torque_rate_limit_nm_s),
      setpoint_(config_.adjustment),
      monitor_(kinematics_.model(), config_),
      tip_(config_),
      recorder_(static_cast<std::size_t>(config_.flight_recorder_ticks)) {}

bool Supervisor::state_is_finite() const noexcept {
  return std::isfinite(state_.stamp_s) && state_.q_active.allFinite() && state_.qd_active.allFinite() &&
         state_.tau_active.allFinite() && state_.q_passive.allFinite();
}

bool Supervisor::joints_within_range() const noexcept {
  const ApolloModel& model = kinematics_.model();
  for (int i = 0; i < kNumJoints; ++i) {
    const double q = i < kNumActiveJoints ? state_.q_active(i) : state_.q_passive(i - kNumActiveJoints);
    const JointLimits& limit = model.joint_limits[static_cast<std::size_t>(i)];
    if (!(q >= limit.position_min_rad - kJointRangeMarginRad && q <= limit.position_max_rad + kJointRangeMarginRad))
      return false;
  }
  return true;
}

void Supervisor::update_kinematics() noexcept {
  record_.q_active = state_.q_active;
  record_.q_passive = state_.q_passive;
  Vector6d joints;
  joints << state_.q_active, state_.q_passive;
  kinematics_.kinematics(joints, arm_);  // W, T, J_W and g(q) from one forward pass
  record_.O_W = arm_.O_W;
  record_.O_T = arm_.O_T;
}

void Supervisor::capture_lock() noexcept {
  O_W_locked_ = record_.O_W;
  impedance_.reset();
  setpoint_.reset(record_.O_W);
}

// ------------------------------------------------------------------ commands

CommandStatus Supervisor::enable(double t_s) noexcept {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ != Mode::kDisabled) return CommandStatus::kAccepted;
  if (backend_.lifecycle_state() == LifecycleState::kUnconfigured &&
      lifecycle_step(backend_, &JointBackend::configure) != HalStatus::kOk)
    return CommandStatus::kBackendError;
  if (lifecycle_step(backend_, &JointBackend::activate) != HalStatus::kOk) return CommandStatus::kBackendError;
  if (backend_.read(t_s, state_) != HalStatus::kOk || !state_is_finite()) {
    lifecycle_step(backend_, &JointBackend::deactivate);
    return CommandStatus::kBackendError;
  }
  if (!joints_within_range()) {
    lifecycle_step(backend_, &JointBackend::deactivate);
    return CommandStatus::kRejectedJointOutOfRange;
  }
  if (!start_frames()) {
    lifecycle_step(backend_, &JointBackend::deactivate);
    return CommandStatus::kBackendError;
  }
  velocity_.reset(state_.q_active);
  monitor_.start(state_);
  record_.qd_filtered.setZero();
  // Preload the motors with gravity before the brakes open, so the rate
  // limiter does not start from zero and let the arm sag.
  safety_.reset(arm_.gravity_torque);
  JointCommand preload;
  preload.tau_active = arm_.gravity_torque.cwiseMax(-safety_.torque_limit()).cwiseMin(safety_.torque_limit());
  if (backend_.write(t_s, preload) != HalStatus::kOk || backend_.set_brakes(false) != HalStatus::kOk) {
    backend_.set_brakes(true);
    lifecycle_step(backend_, &JointBackend::deactivate);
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

bool Supervisor::start_frames() noexcept {
  update_kinematics();
  try {
    capture_insertion_frame();
    tip_.place_default_workspace(record_.O_W, record_.O_T);
    return true;
  } catch (...) {
    return false;  // W and T do not make a probe (a degenerate model): nothing to enable
  }
}

CommandStatus Supervisor::disable() noexcept {
  if (move_active()) end_move(MoveOutcome::kAborted, t_last_);
  backend_.set_brakes(true);
  if (backend_.lifecycle_state() == LifecycleState::kActive) {
    // Only let go of the arm once the brakes hold it: a failed brake is a
    // FAULT whose safe output keeps the motors holding (gravity + damping).
    JointState check;
    if (backend_.read(t_last_, check) == HalStatus::kOk && !check.brakes_engaged) {
      state_.brakes_engaged = false;
      monitor_.report_brake_failure();
      latch_fault(FaultCause::kBrakeFailure);
      return CommandStatus::kBackendError;
    }
    JointCommand zero;
    backend_.write(t_last_, zero);
    lifecycle_step(backend_, &JointBackend::deactivate);
  }
  record_.tau_requested.setZero();
  record_.tau_command.setZero();
  if (mode_ != Mode::kFault) mode_ = Mode::kDisabled;
  record_.mode = mode_;
  return mode_ == Mode::kFault ? CommandStatus::kRejectedInFault : CommandStatus::kAccepted;
}

CommandStatus Supervisor::request_mode(Mode mode) noexcept {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  if (mode != Mode::kLocked && mode != Mode::kFree && mode != Mode::kAdjustment) return CommandStatus::kRejectedInvalid;
  if (move_active()) end_move(MoveOutcome::kAborted, t_last_);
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

CommandStatus Supervisor::set_wrist_goal(const Eigen::Vector3d& O_W_goal) noexcept {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  if (mode_ != Mode::kAdjustment || move_active()) return CommandStatus::kRejectedInvalid;
  return setpoint_.set_goal(O_W_goal) ? CommandStatus::kAccepted : CommandStatus::kRejectedInvalid;
}

CommandStatus Supervisor::recover(double t_s) noexcept {
  if (mode_ != Mode::kFault) {
    // Nothing latched, but a backend that failed while DISABLED (a read
    // between sessions) is in ERROR: recover it too, or enable() cannot.
    if (backend_.lifecycle_state() == LifecycleState::kError &&
        lifecycle_step(backend_, &JointBackend::recover) != HalStatus::kOk)
      return CommandStatus::kBackendError;
    return CommandStatus::kAccepted;
  }
  if (backend_.lifecycle_state() == LifecycleState::kError &&
      lifecycle_step(backend_, &JointBackend::recover) != HalStatus::kOk)
    return CommandStatus::kBackendError;
  // Re-check: the backend must read a finite state before we leave FAULT.
  if (backend_.read(t_s, state_) != HalStatus::kOk || !state_is_finite()) {
    backend_.signal_error();
    return CommandStatus::kBackendError;
  }
  update_kinematics();
  backend_.set_brakes(true);
  // Re-check: the brakes must hold before the motors let go of the arm.
  if (backend_.read(t_s, state_) != HalStatus::kOk || !state_.brakes_engaged) return CommandStatus::kBackendError;
  if (backend_.lifecycle_state() == LifecycleState::kActive) lifecycle_step(backend_, &JointBackend::deactivate);
  mode_ = Mode::kDisabled;
  fault_ = FaultCause::kNone;
  has_last_t_ = false;
  monitor_.clear_brake_failure();
  recorder_.clear_dump();
  return CommandStatus::kAccepted;
}

void Supervisor::latch_fault(FaultCause cause) noexcept {
  if (mode_ != Mode::kFault) fault_ = cause;  // keep the first cause
  mode_ = Mode::kFault;
  if (move_active()) end_move(MoveOutcome::kFault, record_.t_s);
}

// ------------------------------------------------------------------ estimation

void Supervisor::attach_estimator(std::shared_ptr<JacobianEstimator> estimator) noexcept {
  attach_estimator(estimator.get());
  estimator_owner_ = std::move(estimator);
}

void Supervisor::attach_estimator(JacobianEstimator* estimator) noexcept {
  if (estimator != estimator_owner_.get()) estimator_owner_.reset();
  estimator_ = estimator;
  ticks_since_estimate_ = 0;
  estimator_failures_in_a_row_ = 0;
  tissue_ = TipTissueMotion{};
  if (estimator_) {
    estimator_->begin_sequence();
    refresh_jacobian();
  }
}

void Supervisor::set_insertion_frame(const InsertionFrame& frame) noexcept {
  frame_ = frame;
  tissue_ = TipTissueMotion{};
  if (estimator_) {
    estimator_->begin_sequence();
    refresh_jacobian();
  }
}

void Supervisor::capture_insertion_frame() { set_insertion_frame(InsertionFrame::from_points(record_.O_W, record_.O_T)); }

void Supervisor::refresh_jacobian() noexcept {
  if (!estimator_) return;
  const TargetingConfig& tc = config_.targeting;
  const Eigen::Matrix3d& I_J = estimator_fallback() ? tc.fallback_J : estimator_->J();
  Eigen::Vector3d singular;  // from the inverse's own decomposition
  // (R^T J R)^-1 = R^T J^-1 R: the inverse maps like J itself.
  J_.O_J_inverse = frame_.J_to_base(clamped_inverse(I_J, tc.min_singular_value, &singular));
  J_.smallest_singular_value = singular.allFinite() ? singular(2) : std::numeric_limits<double>::quiet_NaN();
  J_.invertible = J_.smallest_singular_value >= tc.min_singular_value;
  J_.O_J = frame_.J_to_base(I_J);
  ++J_.version;
  record_.I_J = I_J;
}

void Supervisor::refresh_tissue_motion() noexcept {
  const TissueMotionEstimate estimate = estimator_->tissue_motion();
  const bool modelled = estimate.modelled && !estimator_fallback() && estimate.I_velocity_m_s.allFinite() &&
                        estimate.I_breathing_m.allFinite();
  if (!modelled) {
    tissue_ = TipTissueMotion{};
    return;
  }
  const Eigen::Vector3d O_breathing = frame_.vector_to_base(estimate.I_breathing_m);
  const double period_s = config_.targeting.estimator_decimation * config_.period_s;
  tissue_.O_breathing_velocity_m_s =
      tissue_.modelled ? Eigen::Vector3d((O_breathing - tissue_.O_breathing_m) / period_s) : Eigen::Vector3d::Zero();
  tissue_.O_breathing_m = O_breathing;
  tissue_.O_velocity_m_s = frame_.vector_to_base(estimate.I_velocity_m_s);
  tissue_.age_s = 0.0;
  tissue_.modelled = true;
}

void Supervisor::run_estimator() noexcept {
  if (!estimator_) return;
  if (++ticks_since_estimate_ < config_.targeting.estimator_decimation) {
    // The breathing is extrapolated over at most two estimator periods.
    tissue_.age_s = std::min(ticks_since_estimate_, 2 * config_.targeting.estimator_decimation) * config_.period_s;
    return;
  }
  ticks_since_estimate_ = 0;
  const EstimatorStatus status =
      estimator_->update_absolute(frame_.point_to_insertion(record_.O_W), frame_.point_to_insertion(record_.O_T));
  // Staleness: the estimate is kept up while samples are used or merely too
  // small; rejected or reverted samples in a row mean it is not.
  const bool failed = status == EstimatorStatus::kRejected || status == EstimatorStatus::kReverted;
  const bool was_stale = estimator_fallback();
  estimator_failures_in_a_row_ = failed ? estimator_failures_in_a_row_ + 1 : 0;
  const bool fallback_changed = estimator_fallback() != was_stale;
  if (status == EstimatorStatus::kUpdated) {
    ++estimator_updates_;
    tip_.count_estimator_update();
  }
  // kSkipped can change J too (leaky estimators relax toward their prior).
  if (status == EstimatorStatus::kUpdated || status == EstimatorStatus::kSkipped || fallback_changed)
    refresh_jacobian();
  // Every call advances the tissue states (even a rejected sample: time goes on).
  refresh_tissue_motion();
}

// ------------------------------------------------------------------ tip targeting

void Supervisor::set_workspace(const TargetingWorkspace& workspace) { tip_.set_workspace(workspace); }

CommandStatus Supervisor::refuse_move(CommandStatus why) noexcept {
  // The robot holds where it is.
  if (mode_ == Mode::kFree || mode_ == Mode::kAdjustment) request_mode(Mode::kLocked);
  return why;
}

CommandStatus Supervisor::start_tip_move(const TipMoveRequest& request) noexcept {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  CommandStatus why = tip_.check_request(request, estimator_ != nullptr);
  if (why == CommandStatus::kAccepted) {
    refresh_jacobian();
    why = tip_.check_jacobian(request, record_.O_W, record_.O_T, J_);
  }
  // No refusal for J alone before the motion that could teach it (identification).
  const bool identify = why != CommandStatus::kAccepted && tip_.identification_may_help(why);
  if (why != CommandStatus::kAccepted && !identify) return refuse_move(why);
  if (move_active()) end_move(MoveOutcome::kAborted, t_last_);
  if (identify) {
    Eigen::Matrix3d O_axes;
    for (int i = 0; i < 3; ++i) O_axes.col(i) = frame_.vector_to_base(Eigen::Vector3d::Unit(i));
    tip_.start_identification(request, t_last_, record_.O_W, O_axes);
  } else {
    tip_.start(request, t_last_, record_.O_W, record_.O_T, J_);
  }
  mode_ = Mode::kAdjustment;
  impedance_.reset();
  setpoint_.reset(record_.O_W);
  return CommandStatus::kAccepted;
}

void Supervisor::end_move(MoveOutcome outcome, double t_s) noexcept {
  tip_.end(outcome, t_s, record_.O_T);
  if (mode_ == Mode::kAdjustment) {
    capture_lock();  // hold where the move ended
    mode_ = Mode::kLocked;
  }
}

// ------------------------------------------------------------------ the tick

TickStatus Supervisor::tick(double t_s) noexcept {
  ++tick_count_;
  record_.t_s = t_s;
  const double dt = has_last_t_ ? t_s - t_last_ : config_.period_s;
  if (mode_ == Mode::kDisabled) return tick_disabled(t_s);

  // read (the monitors on the reading itself: a glitched one is never used)
  const bool fresh = mode_ == Mode::kFault ? read_in_fault(t_s, dt) : read_and_check(t_s, dt);
  if (fresh) {
    update_kinematics();
    monitor_.trust(state_);
    record_.qd_filtered = velocity_.update(state_.q_active, dt > 0.0 ? dt : config_.period_s);
  }
  // monitor
  if (mode_ != Mode::kFault && fresh) {
    const FaultCause cause =
        monitor_.check_velocities(record_.qd_filtered, state_.qd_active, dt > 0.0 ? dt : config_.period_s);
    if (cause != FaultCause::kNone) latch_fault(cause);
  }
  if (mode_ == Mode::kFault) {
    write_safe_output(t_s, dt, fresh);
    finish_tick(TickStatus::kFault);
    return TickStatus::kFault;
  }
  t_last_ = t_s;
  has_last_t_ = true;
  run_estimator();

  // law (the mode's, or the tip move's)
  const Eigen::Vector3d O_force = law(t_s, dt);
  if (mode_ != Mode::kFree) {
    const FaultCause following = monitor_.check_following(record_.O_W_setpoint, record_.O_W);
    if (following != FaultCause::kNone) latch_fault(following);
  }
  record_.O_force_at_W = O_force;
  record_.tau_requested = arm_.gravity_torque + arm_.wrist_jacobian.transpose() * O_force;

  // safety filter -> write
  TickStatus status = mode_ == Mode::kFault ? TickStatus::kFault : filter_and_write(t_s, dt);
  if (mode_ == Mode::kFault) {
    write_safe_output(t_s, dt, true);
    status = TickStatus::kFault;
  }
  finish_tick(status);
  return status;
}

TickStatus Supervisor::tick_disabled(double t_s) noexcept {
  // Readable when inactive: keep monitoring, command nothing.
  if (backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite()) update_kinematics();
  record_.tau_requested.setZero();
  record_.tau_command.setZero();
  finish_tick(TickStatus::kDisabled);
  return TickStatus::kDisabled;
}

bool Supervisor::read_and_check(double t_s, double dt_s) noexcept {
  FaultCause cause = monitor_.check_timing(t_s, dt_s);
  if (cause == FaultCause::kNone) {
    if (backend_.read(t_s, state_) != HalStatus::kOk)
      cause = FaultCause::kBackendReadError;
    else if (!state_is_finite())
      cause = FaultCause::kNonFiniteState;
    else
      cause = monitor_.check_reading(state_, dt_s);  // the last trusted reading stays on a glitch
  }
  if (cause == FaultCause::kNone) return true;
  latch_fault(cause);
  return false;
}

bool Supervisor::read_in_fault(double t_s, double dt_s) noexcept {
  // Keep monitoring in FAULT, trusting only readings consistent with the last good one.
  const bool fresh = backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite() &&
                     monitor_.check_reading(state_, dt_s > 0.0 ? dt_s : config_.period_s) == FaultCause::kNone;
  if (fresh && dt_s > 0.0) t_last_ = t_s;  // the velocity estimate keeps its time base
  return fresh;
}

Eigen::Vector3d Supervisor::law(double t_s, double dt_s) noexcept {
  const Eigen::Vector3d O_v_W = arm_.wrist_jacobian * record_.qd_filtered;
  const bool integrate = !limited_last_tick_;
  record_.O_T_setpoint = record_.O_T;
  if (mode_ == Mode::kAdjustment && move_active()) {
    const TipStep step = tip_.step(t_s, dt_s, record_.O_W, record_.O_T, O_v_W, J_, tissue_, integrate);
    record_.O_T_setpoint = step.O_T_setpoint;
    if (step.outcome == MoveOutcome::kActive) {
      record_.O_W_setpoint = step.O_W_setpoint;
      return step.O_force_at_W;
    }
    end_move(step.outcome, t_s);  // LOCKED where it ended
  }
  switch (mode_) {
    case Mode::kFree:
      record_.O_W_setpoint = record_.O_W;
      return -config_.free_damping_n_s_m * O_v_W;
    case Mode::kLocked:
      record_.O_W_setpoint = O_W_locked_;
      return impedance_.force(O_W_locked_, Eigen::Vector3d::Zero(), record_.O_W, O_v_W, dt_s, integrate);
    case Mode::kAdjustment:
      record_.O_W_setpoint = setpoint_.step(dt_s);
      return impedance_.force(record_.O_W_setpoint, setpoint_.velocity(), record_.O_W, O_v_W, dt_s, integrate);
    default:
      return Eigen::Vector3d::Zero();
  }
}

TickStatus Supervisor::filter_and_write(double t_s, double dt_s) noexcept {
  const SafetyFilterStatus filtered = safety_.filter(record_.tau_requested, dt_s, record_.tau_command);
  limited_last_tick_ = filtered != SafetyFilterStatus::kOk;
  if (filtered == SafetyFilterStatus::kNonFinite) {
    latch_fault(FaultCause::kNonFiniteCommand);
  } else {
    JointCommand command;
    command.tau_active = record_.tau_command;
    if (backend_.write(t_s, command) != HalStatus::kOk) latch_fault(FaultCause::kBackendWriteError);
  }
  return limited_last_tick_ ? TickStatus::kLimited : TickStatus::kOk;
}

void Supervisor::write_safe_output(double t_s, double dt_s, bool state_fresh) noexcept {
  // The safe output is brakes on and zero torque. While the brakes do not
  // report engaged (engaging, or failed), the motors hold the arm instead:
  // gravity compensation plus joint damping, so that it does not fall.
  backend_.set_brakes(true);
  record_.tau_requested.setZero();
  record_.O_force_at_W.setZero();
  record_.O_W_setpoint = record_.O_W;
  Eigen::Vector3d tau = Eigen::Vector3d::Zero();
  if (!monitor_.brakes_must_be_held(state_.brakes_engaged)) {
    safety_.reset(Eigen::Vector3d::Zero());
  } else {
    // Gravity of the last trusted reading; damping only on a fresh one.
    record_.tau_requested = monitor_.hold_torque(arm_.gravity_torque, record_.qd_filtered, state_fresh);
    if (safety_.filter(record_.tau_requested, dt_s > 0.0 ? dt_s : config_.period_s, tau) ==
        SafetyFilterStatus::kNonFinite)
      tau.setZero();
  }
  if (backend_.lifecycle_state() != LifecycleState::kActive) tau.setZero();  // nothing can be commanded
  record_.tau_command = tau;
  if (backend_.lifecycle_state() == LifecycleState::kActive) {
    JointCommand command;
    command.tau_active = tau;
    backend_.write(t_s, command);
  }
}

void Supervisor::finish_tick(TickStatus status) noexcept {
  record_.mode = mode_;
  record_.fault = fault_;
  record_.status = status;
  record_.move = tip_.result().outcome;
  record_.estimator_fallback = estimator_fallback();
  record_.brakes_engaged = state_.brakes_engaged;
  record_.brake_failure = monitor_.brake_failure();
  recorder_.push(record_);
  if (mode_ == Mode::kFault) recorder_.freeze();
}

}  // namespace freewrist
