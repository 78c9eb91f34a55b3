#include "freewrist/control/supervisor.hpp"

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
    case FaultCause::kWatchdog: return "watchdog";
    case FaultCause::kEncoderJump: return "encoder_jump";
    case FaultCause::kVelocityLimit: return "velocity_limit";
    case FaultCause::kFollowingError: return "following_error";
    case FaultCause::kBrakeFailure: return "brake_failure";
    case FaultCause::kEncoderMismatch: return "encoder_mismatch";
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
    case CommandStatus::kRejectedNoEstimator: return "rejected_no_estimator";
    case CommandStatus::kRejectedOutsideWorkspace: return "rejected_outside_workspace";
    case CommandStatus::kRejectedIllConditioned: return "rejected_ill_conditioned";
    case CommandStatus::kRejectedStepTooLarge: return "rejected_step_too_large";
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
      drive_velocity_(config_.period_s, config_.velocity_filter_cutoff_hz),
      impedance_(config_.impedance),
      safety_(motor_torque_limits(kinematics_.model(), config_.torque_limit_scale), config_.torque_rate_limit_nm_s),
      setpoint_(config_.adjustment),
      tip_setpoint_(config_.targeting.tip_setpoint),
      tip_law_(config_.targeting.closed_loop),
      recorder_(static_cast<std::size_t>(config_.flight_recorder_ticks)) {}

bool Supervisor::state_is_finite() const noexcept {
  return std::isfinite(state_.stamp_s) && state_.q_active.allFinite() && state_.qd_active.allFinite() &&
         state_.tau_active.allFinite() && state_.q_passive.allFinite();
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
  drive_velocity_.reset(Eigen::Vector3d::Zero());
  velocity_mismatch_ticks_ = 0;
  q_previous_reading_ << state_.q_active, state_.q_passive;
  has_previous_reading_ = true;
  record_.qd_filtered.setZero();
  capture_insertion_frame();
  if (!workspace_from_user_)
    workspace_ = TargetingWorkspace::around_probe(record_.O_W, record_.O_T, NominalPose::kWristToOrificeM, 0.0);
  // Preload the motors with gravity before the brakes open, so the rate
  // limiter does not start from zero and let the arm sag.
  safety_.reset(arm_.gravity_torque);
  JointCommand preload;
  preload.tau_active = arm_.gravity_torque.cwiseMax(-safety_.torque_limit()).cwiseMin(safety_.torque_limit());
  if (backend_.write(t_s, preload) != HalStatus::kOk || backend_.set_brakes(false) != HalStatus::kOk) {
    backend_.set_brakes(true);
    backend_.deactivate();
    return CommandStatus::kBackendError;
  }
  t_last_ = t_s;
  has_last_t_ = true;
  limited_last_tick_ = false;
  overruns_in_a_row_ = 0;
  capture_lock();
  mode_ = Mode::kLocked;
  record_.mode = mode_;
  record_.O_W_setpoint = O_W_locked_;
  record_.tau_command = preload.tau_active;
  return CommandStatus::kAccepted;
}

CommandStatus Supervisor::disable() {
  if (move_active()) end_move(MoveOutcome::kAborted, t_last_);
  backend_.set_brakes(true);
  if (backend_.lifecycle_state() == LifecycleState::kActive) {
    // Only let go of the arm once the brakes hold it: a failed brake is a
    // FAULT whose safe output keeps the motors holding (gravity + damping).
    JointState check;
    if (backend_.read(t_last_, check) == HalStatus::kOk && !check.brakes_engaged) {
      state_.brakes_engaged = false;
      brake_failure_ = true;
      latch_fault(FaultCause::kBrakeFailure);
      return CommandStatus::kBackendError;
    }
    JointCommand zero;
    backend_.write(t_last_, zero);
    backend_.deactivate();
  }
  record_.tau_requested.setZero();
  record_.tau_command.setZero();
  if (mode_ != Mode::kFault) mode_ = Mode::kDisabled;
  record_.mode = mode_;
  return mode_ == Mode::kFault ? CommandStatus::kRejectedInFault : CommandStatus::kAccepted;
}

CommandStatus Supervisor::request_mode(Mode mode) {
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

CommandStatus Supervisor::set_wrist_goal(const Eigen::Vector3d& O_W_goal) {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  if (mode_ != Mode::kAdjustment || move_active()) return CommandStatus::kRejectedInvalid;
  return setpoint_.set_goal(O_W_goal) ? CommandStatus::kAccepted : CommandStatus::kRejectedInvalid;
}

CommandStatus Supervisor::recover(double t_s) {
  if (mode_ != Mode::kFault) {
    // Nothing latched, but a backend that failed while DISABLED (a read
    // between sessions) is in ERROR: recover it too, or enable() cannot.
    if (backend_.lifecycle_state() == LifecycleState::kError && backend_.recover() != HalStatus::kOk)
      return CommandStatus::kBackendError;
    return CommandStatus::kAccepted;
  }
  if (backend_.lifecycle_state() == LifecycleState::kError && backend_.recover() != HalStatus::kOk)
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
  if (backend_.lifecycle_state() == LifecycleState::kActive) backend_.deactivate();
  mode_ = Mode::kDisabled;
  fault_ = FaultCause::kNone;
  has_last_t_ = false;
  brake_failure_ = false;
  brake_wait_ticks_ = 0;
  recorder_.clear_dump();
  return CommandStatus::kAccepted;
}

void Supervisor::write_safe_output(double t_s, double dt_s, bool state_fresh) noexcept {
  // The safe output is brakes on and zero torque. While the brakes do not
  // report engaged (engaging, or failed), the motors hold the arm instead:
  // gravity compensation plus joint damping, so that it does not fall.
  backend_.set_brakes(true);
  record_.tau_requested.setZero();
  record_.O_force_at_W.setZero();
  record_.O_W_setpoint = record_.O_W;
  const bool engaged = state_.brakes_engaged;
  Eigen::Vector3d tau = Eigen::Vector3d::Zero();
  if (engaged) {
    brake_wait_ticks_ = 0;
    safety_.reset(Eigen::Vector3d::Zero());
  } else {
    if (++brake_wait_ticks_ > config_.monitor.brake_engage_timeout_ticks) brake_failure_ = true;
    // Gravity of the last trusted reading; damping only on a fresh one.
    record_.tau_requested = arm_.gravity_torque;
    if (state_fresh) record_.tau_requested -= config_.monitor.brake_wait_damping_nm_s_rad * record_.qd_filtered;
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
  if (estimator_) {
    estimator_->begin_sequence();
    refresh_jacobian();
  }
}

void Supervisor::set_insertion_frame(const InsertionFrame& frame) noexcept {
  frame_ = frame;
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
  O_J_inverse_ = frame_.J_to_base(clamped_inverse(I_J, tc.min_singular_value, &singular));
  J_invertible_ = singular.allFinite() && singular(2) >= tc.min_singular_value;
  O_J_ = frame_.J_to_base(I_J);
  record_.I_J = I_J;
}

void Supervisor::run_estimator() noexcept {
  if (!estimator_ || ++ticks_since_estimate_ < config_.targeting.estimator_decimation) return;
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
    if (move_active()) ++move_.estimator_updates;
  }
  // kSkipped can change J too (leaky estimators relax toward their prior).
  if (status == EstimatorStatus::kUpdated || status == EstimatorStatus::kSkipped || fallback_changed)
    refresh_jacobian();
}

// ------------------------------------------------------------------ tip targeting

void Supervisor::set_workspace(const TargetingWorkspace& workspace) {
  workspace.validate();
  workspace_ = workspace;
  workspace_from_user_ = true;
}

CommandStatus Supervisor::refuse_move(CommandStatus why) {
  // The robot holds where it is.
  if (mode_ == Mode::kFree || mode_ == Mode::kAdjustment) request_mode(Mode::kLocked);
  return why;
}

CommandStatus Supervisor::start_tip_move(const TipMoveRequest& request) {
  if (mode_ == Mode::kFault) return CommandStatus::kRejectedInFault;
  if (mode_ == Mode::kDisabled) return CommandStatus::kRejectedDisabled;
  last_workspace_check_ = WorkspaceCheck::kInside;
  if (!estimator_) return refuse_move(CommandStatus::kRejectedNoEstimator);
  if (!request.O_T_target.allFinite() || !std::isfinite(request.tolerance_m) || !(request.tolerance_m > 0.0) ||
      !std::isfinite(request.timeout_s) || !(request.timeout_s > 0.0))
    return refuse_move(CommandStatus::kRejectedInvalid);
  last_workspace_check_ = workspace_.check(request.O_T_target);
  if (last_workspace_check_ != WorkspaceCheck::kInside) return refuse_move(CommandStatus::kRejectedOutsideWorkspace);
  refresh_jacobian();
  if (!J_invertible_) return refuse_move(CommandStatus::kRejectedIllConditioned);
  const Eigen::Vector3d wrist_step = O_J_inverse_ * (request.O_T_target - record_.O_T);
  if (!(wrist_step.norm() <= config_.targeting.max_wrist_step_m))
    return refuse_move(CommandStatus::kRejectedStepTooLarge);
  if (move_active()) end_move(MoveOutcome::kAborted, t_last_);

  move_request_ = request;
  move_ = MoveResult{};
  move_.outcome = MoveOutcome::kActive;
  move_.law = request.law;
  move_.t_start_s = t_last_;
  move_.O_T_start = record_.O_T;
  move_.O_T_target = request.O_T_target;
  move_.O_W_start = record_.O_W;
  move_.O_W_goal = record_.O_W + wrist_step;
  move_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  mode_ = Mode::kAdjustment;
  impedance_.reset();
  setpoint_.reset(record_.O_W);
  if (request.law == TipLaw::kOpenLoop) setpoint_.set_goal(move_.O_W_goal);
  tip_setpoint_.reset(record_.O_T);
  tip_setpoint_.set_goal(request.O_T_target);
  tip_law_.reset();
  dwell_s_ = 0.0;
  return CommandStatus::kAccepted;
}

void Supervisor::end_move(MoveOutcome outcome, double t_s) noexcept {
  move_.outcome = outcome;
  move_.t_end_s = t_s;
  move_.O_T_end = record_.O_T;
  move_.tip_error_m = (move_.O_T_target - record_.O_T).norm();
  if (mode_ == Mode::kAdjustment) {
    capture_lock();  // hold where the move ended
    mode_ = Mode::kLocked;
  }
}

void Supervisor::update_move(double t_s, double dt_s) noexcept {
  const TargetingConfig& tc = config_.targeting;
  const double elapsed = t_s - move_.t_start_s;
  const double tip_error = (move_.O_T_target - record_.O_T).norm();
  // The time it came within 0.5 mm for good: NaN while outside.
  if (tip_error > 0.5e-3)
    move_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  else if (std::isnan(move_.time_to_half_mm_s))
    move_.time_to_half_mm_s = elapsed;
  if (!J_invertible_) return end_move(MoveOutcome::kIllConditioned, t_s);
  bool within = false;
  if (move_.law == TipLaw::kOpenLoop) {
    // Eq. 4, re-evaluated with the latest J.
    move_.O_W_goal = move_.O_W_start + O_J_inverse_ * (move_.O_T_target - move_.O_T_start);
    if (!((move_.O_W_goal - move_.O_W_start).norm() <= tc.max_wrist_step_m))
      return end_move(MoveOutcome::kIllConditioned, t_s);
    setpoint_.set_goal(move_.O_W_goal);
    record_.O_W_setpoint = setpoint_.step(dt_s);
    record_.O_T_setpoint = move_.O_T_target;
    within = setpoint_.arrived() && (record_.O_W - move_.O_W_goal).norm() <= move_request_.tolerance_m;
  } else {
    record_.O_T_setpoint = tip_setpoint_.step(dt_s);
    within = tip_setpoint_.arrived() && tip_error <= move_request_.tolerance_m;
  }
  dwell_s_ = within ? dwell_s_ + dt_s : 0.0;
  if (dwell_s_ >= tc.dwell_s) return end_move(MoveOutcome::kArrived, t_s);
  if (elapsed >= move_request_.timeout_s) return end_move(MoveOutcome::kTimeout, t_s);
}

Eigen::Vector3d Supervisor::closed_loop_force(double dt_s, const Eigen::Vector3d& O_v_W, bool integrate) noexcept {
  // Eq. 18: the tip error mapped to W by J^-1, PI on it, damping on the velocity error.
  const Eigen::Vector3d e_W = O_J_inverse_ * (record_.O_T_setpoint - record_.O_T);
  const Eigen::Vector3d O_v_W_desired = O_J_inverse_ * tip_setpoint_.velocity();
  record_.O_W_setpoint = record_.O_W + e_W;
  return tip_law_.force_from_error(e_W, O_v_W_desired - O_v_W, dt_s, integrate);
}

FaultCause Supervisor::check_readings(double dt_s) const noexcept {
  // An encoder cannot move further in one tick than its joint's top speed
  // allows: more is a glitch (a dropped line, a wrap, a loose connector).
  if (!has_previous_reading_) return FaultCause::kNone;
  const ApolloModel& model = kinematics_.model();
  const double margin = config_.monitor.encoder_jump_margin_rad;
  for (int j = 0; j < kNumJoints; ++j) {
    const double now = j < kNumActiveJoints ? state_.q_active(j) : state_.q_passive(j - kNumActiveJoints);
    const double bound = model.joint_limits[j].velocity_max_rad_s * dt_s + margin;
    if (!(std::abs(now - q_previous_reading_(j)) <= bound)) return FaultCause::kEncoderJump;
  }
  return FaultCause::kNone;
}

void Supervisor::finish_tick(TickStatus status) noexcept {
  record_.mode = mode_;
  record_.fault = fault_;
  record_.status = status;
  record_.move = move_.outcome;
  record_.estimator_fallback = estimator_fallback();
  record_.brakes_engaged = state_.brakes_engaged;
  record_.brake_failure = brake_failure_;
  recorder_.push(record_);
  if (mode_ == Mode::kFault) recorder_.freeze();
}

TickStatus Supervisor::tick(double t_s) noexcept {
  ++tick_count_;
  record_.t_s = t_s;
  const double dt = has_last_t_ ? t_s - t_last_ : config_.period_s;

  if (mode_ == Mode::kDisabled) {
    // Readable when inactive: keep monitoring, command nothing.
    if (backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite()) update_kinematics();
    record_.tau_requested.setZero();
    record_.tau_command.setZero();
    finish_tick(TickStatus::kDisabled);
    return TickStatus::kDisabled;
  }

  bool fresh = false;  // a finite reading arrived this tick
  if (mode_ != Mode::kFault) {
    const WatchdogConfig& wd = config_.watchdog;
    const bool overrun = dt > config_.period_s * (1.0 + wd.overrun_tolerance);
    overruns_in_a_row_ = overrun ? overruns_in_a_row_ + 1 : 0;
    overruns_ += overrun ? 1 : 0;
    if (!std::isfinite(t_s) || !(dt > 0.0)) {
      latch_fault(FaultCause::kClockNotMonotonic);
    } else if (dt > wd.max_tick_interval_periods * config_.period_s ||
               overruns_in_a_row_ >= wd.max_consecutive_overruns) {
      latch_fault(FaultCause::kWatchdog);
    } else if (backend_.read(t_s, state_) != HalStatus::kOk) {
      latch_fault(FaultCause::kBackendReadError);
    } else if (!state_is_finite()) {
      latch_fault(FaultCause::kNonFiniteState);
    } else {
      const FaultCause glitch = check_readings(dt);
      if (glitch != FaultCause::kNone) {
        latch_fault(glitch);  // the glitched reading is not used: the last good one stays
      } else {
        fresh = true;
      }
    }
  } else {
    // Keep monitoring in FAULT, trusting only readings consistent with the last good one.
    fresh = backend_.read(t_s, state_) == HalStatus::kOk && state_is_finite() &&
            check_readings(dt > 0.0 ? dt : config_.period_s) == FaultCause::kNone;
    if (fresh && dt > 0.0) t_last_ = t_s;  // the velocity estimate keeps its time base
  }
  if (fresh) {
    update_kinematics();
    q_previous_reading_ << state_.q_active, state_.q_passive;
    has_previous_reading_ = true;
    record_.qd_filtered = velocity_.update(state_.q_active, dt > 0.0 ? dt : config_.period_s);
  }

  if (mode_ != Mode::kFault && fresh) {
    const ApolloModel& model = kinematics_.model();
    const MonitorConfig& mon = config_.monitor;
    for (int i = 0; i < kNumActiveJoints; ++i)
      if (std::abs(record_.qd_filtered(i)) > model.joint_limits[i].velocity_max_rad_s * mon.velocity_limit_scale)
        latch_fault(FaultCause::kVelocityLimit);
    // The drives' own velocity, filtered alike (its position integrates like a
    // filtered derivative), must agree with the position readings.
    const Eigen::Vector3d& drive = drive_velocity_.update_rate(state_.qd_active, dt > 0.0 ? dt : config_.period_s);
    const bool mismatch = mon.velocity_mismatch_limit_rad_s > 0.0 &&
                          (drive - record_.qd_filtered).cwiseAbs().maxCoeff() > mon.velocity_mismatch_limit_rad_s;
    velocity_mismatch_ticks_ = mismatch ? velocity_mismatch_ticks_ + 1 : 0;
    if (velocity_mismatch_ticks_ > mon.velocity_mismatch_ticks) latch_fault(FaultCause::kEncoderMismatch);
  }
  if (mode_ == Mode::kFault) {
    write_safe_output(t_s, dt, fresh);
    finish_tick(TickStatus::kFault);
    return TickStatus::kFault;
  }

  t_last_ = t_s;
  has_last_t_ = true;
  const Eigen::Vector3d O_v_W = arm_.wrist_jacobian * record_.qd_filtered;
  run_estimator();

  Eigen::Vector3d O_force = Eigen::Vector3d::Zero();
  const bool integrate = !limited_last_tick_;
  record_.O_T_setpoint = record_.O_T;
  if (mode_ == Mode::kAdjustment && move_active()) update_move(t_s, dt);  // may end the move: LOCKED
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
      if (move_active() && move_.law == TipLaw::kClosedLoop) {
        O_force = closed_loop_force(dt, O_v_W, integrate);
      } else {
        if (!move_active()) record_.O_W_setpoint = setpoint_.step(dt);  // open loop stepped it in update_move
        O_force = impedance_.force(record_.O_W_setpoint, setpoint_.velocity(), record_.O_W, O_v_W, dt, integrate);
      }
      break;
    default:
      break;
  }
  // The arm is not where it is told to be: blocked, or its model is badly wrong.
  if (mode_ != Mode::kFree &&
      !((record_.O_W_setpoint - record_.O_W).norm() <= config_.monitor.following_error_limit_m))
    latch_fault(FaultCause::kFollowingError);
  record_.O_force_at_W = O_force;
  record_.tau_requested = arm_.gravity_torque + arm_.wrist_jacobian.transpose() * O_force;

  TickStatus status = TickStatus::kOk;
  if (mode_ != Mode::kFault) {
    const SafetyFilterStatus filtered = safety_.filter(record_.tau_requested, dt, record_.tau_command);
    limited_last_tick_ = filtered != SafetyFilterStatus::kOk;
    status = limited_last_tick_ ? TickStatus::kLimited : TickStatus::kOk;
    if (filtered == SafetyFilterStatus::kNonFinite) {
      latch_fault(FaultCause::kNonFiniteCommand);
    } else {
      JointCommand command;
      command.tau_active = record_.tau_command;
      if (backend_.write(t_s, command) != HalStatus::kOk) latch_fault(FaultCause::kBackendWriteError);
    }
  }
  if (mode_ == Mode::kFault) {
    write_safe_output(t_s, dt, true);
    status = TickStatus::kFault;
  }
  finish_tick(status);
  return status;
}

}  // namespace freewrist
