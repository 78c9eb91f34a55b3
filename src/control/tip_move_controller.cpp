#include "freewrist/control/tip_move_controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "freewrist/linalg.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

TipMoveController::TipMoveController(const ControllerConfig& config)
    : config_(config.targeting),
      max_wrist_error_m_(0.5 * config.monitor.following_error_limit_m),
      wrist_setpoint_(config.adjustment),
      wrist_law_(config.impedance),
      tip_setpoint_(config.targeting.tip_setpoint),
      tip_law_(config.targeting.closed_loop) {}

void TipMoveController::set_workspace(const TargetingWorkspace& workspace) {
  workspace.validate();
  workspace_ = workspace;
  workspace_from_user_ = true;
}

void TipMoveController::place_default_workspace(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T) {
  if (!workspace_from_user_)
    workspace_ = TargetingWorkspace::around_probe(O_W, O_T, NominalPose::kWristToOrificeM, 0.0);
}

CommandStatus TipMoveController::check_request(const TipMoveRequest& request, bool has_estimator) noexcept {
  last_workspace_check_ = WorkspaceCheck::kInside;
  if (!has_estimator) return CommandStatus::kRejectedNoEstimator;
  if (!request.O_T_target.allFinite() || !std::isfinite(request.tolerance_m) || !(request.tolerance_m > 0.0) ||
      !std::isfinite(request.timeout_s) || !(request.timeout_s > 0.0))
    return CommandStatus::kRejectedInvalid;
  last_workspace_check_ = workspace_.check(request.O_T_target);
  if (last_workspace_check_ != WorkspaceCheck::kInside) return CommandStatus::kRejectedOutsideWorkspace;
  return CommandStatus::kAccepted;
}

bool TipMoveController::open_loop_goal(const Eigen::Vector3d& O_W0, const Eigen::Vector3d& O_T0,
                                       const Eigen::Vector3d& O_T_target, const TargetingJacobian& J,
                                       Eigen::Vector3d& O_W_goal_io) const noexcept {
  const Eigen::Vector3d linear = J.O_J_inverse * (O_T_target - O_T0);
  if (config_.open_loop_model == OpenLoopModel::kLinear) {
    O_W_goal_io = O_W0 + linear;
    return O_W_goal_io.allFinite();
  }
  RigidProbeModel model;
  const Eigen::Vector3d guess = O_W_goal_io.allFinite() ? Eigen::Vector3d(O_W_goal_io - O_W0) : linear;
  Eigen::Vector3d dW = linear;  // where the model has no solution (a fold of a coupled J): Eq. 4
  if (model.set(O_W0, O_T0, J.O_J) && !model.solve(O_T_target, guess, dW)) model.solve(O_T_target, linear, dW);
  O_W_goal_io = O_W0 + dW;
  return O_W_goal_io.allFinite();
}

CommandStatus TipMoveController::check_jacobian(const TipMoveRequest& request, const Eigen::Vector3d& O_W,
                                                const Eigen::Vector3d& O_T, const TargetingJacobian& J) const noexcept {
  if (!J.invertible) return CommandStatus::kRejectedIllConditioned;
  Eigen::Vector3d goal = O_W + J.O_J_inverse * (request.O_T_target - O_T);
  if (request.law == TipLaw::kOpenLoop && !open_loop_goal(O_W, O_T, request.O_T_target, J, goal))
    return CommandStatus::kRejectedIllConditioned;  // the rigid model has no W for it
  if (!((goal - O_W).norm() <= config_.max_wrist_step_m)) return CommandStatus::kRejectedStepTooLarge;
  return CommandStatus::kAccepted;
}

bool TipMoveController::identification_may_help(CommandStatus refusal) const noexcept {
  return config_.identification.enabled &&
         (refusal == CommandStatus::kRejectedIllConditioned || refusal == CommandStatus::kRejectedStepTooLarge);
}

void TipMoveController::open_request(const TipMoveRequest& request, double t_s) noexcept {
  request_ = request;
  result_ = MoveResult{};
  result_.outcome = MoveOutcome::kActive;
  result_.law = request.law;
  result_.target_frame = request.target_frame;
  result_.O_T_target = request.O_T_target;
  result_.O_T_target_end = request.O_T_target;
  result_.t_request_s = t_s;
}

void TipMoveController::start(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W,
                              const Eigen::Vector3d& O_T, const TargetingJacobian& J) noexcept {
  open_request(request, t_s);
  begin_move(t_s, O_W, O_T, J);
}

void TipMoveController::start_identification(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W,
                                             const Eigen::Matrix3d& O_axes) noexcept {
  open_request(request, t_s);
  result_.t_start_s = t_s;
  result_.O_W_start = O_W;
  result_.O_W_goal = O_W;
  result_.identified = true;
  result_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  identifying_ = true;
  id_W0_ = O_W;
  id_axes_ = O_axes;
  // sin^2 excursion of amplitude A over a segment S: peak speed pi A / S.
  const IdentificationConfig& id = config_.identification;
  id_segment_s_ = EIGEN_PI * id.amplitude_m / id.max_speed_m_s;
  wrist_law_.reset();
}

void TipMoveController::begin_move(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                   const TargetingJacobian& J) noexcept {
  identifying_ = false;
  result_.t_start_s = t_s;
  result_.O_T_start = O_T;
  result_.O_W_start = O_W;
  result_.O_W_goal = O_W + J.O_J_inverse * (request_.O_T_target - O_T);
  if (request_.law == TipLaw::kOpenLoop) open_loop_goal(O_W, O_T, request_.O_T_target, J, result_.O_W_goal);
  goal_J_version_ = J.version;
  result_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  result_.wrist_travel_max_m = 0.0;
  wrist_law_.reset();
  wrist_setpoint_.reset(O_W);
  if (request_.law == TipLaw::kOpenLoop) wrist_setpoint_.set_goal(result_.O_W_goal);
  tip_setpoint_.reset(O_T);
  tip_setpoint_.set_goal(request_.O_T_target);
  tip_law_.reset();
  dwell_s_ = 0.0;
  has_breathing_ref_ = false;
}

void TipMoveController::end(MoveOutcome outcome, double t_s, const Eigen::Vector3d& O_T) noexcept {
  result_.outcome = outcome;
  result_.t_end_s = t_s;
  result_.O_T_end = O_T;
  result_.tip_error_m = (result_.O_T_target_end - O_T).norm();
  if (identifying_) result_.identification_s = t_s - result_.t_request_s;
  identifying_ = false;
}

TipStep TipMoveController::identification_step(double t_s, double dt_s, const Eigen::Vector3d& O_W,
                                               const Eigen::Vector3d& O_v_W, bool integrate) noexcept {
  // Excursions along x, z (lateral: where J is least known), then y; each
  // A sin^2(pi tau / S), out and back; then a hold of one segment at W_0.
  static constexpr int kAxisOrder[3] = {0, 2, 1};
  TipStep out;
  const double tau = t_s - result_.t_request_s;
  const int excursions = 3 * config_.identification.cycles;
  const int segment = static_cast<int>(std::floor(tau / id_segment_s_));
  out.O_W_setpoint = id_W0_;
  out.O_T_setpoint = result_.O_T_target;
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  if (segment >= 0 && segment < excursions) {
    const Eigen::Vector3d axis = id_axes_.col(kAxisOrder[segment / config_.identification.cycles]);
    const double phase = EIGEN_PI * (tau - segment * id_segment_s_) / id_segment_s_;
    const double amplitude = config_.identification.amplitude_m;
    out.O_W_setpoint += amplitude * std::sin(phase) * std::sin(phase) * axis;
    velocity = amplitude * EIGEN_PI / id_segment_s_ * std::sin(2.0 * phase) * axis;
  }
  out.O_force_at_W = wrist_law_.force(out.O_W_setpoint, velocity, O_W, O_v_W, dt_s, integrate);
  return out;
}

TipStep TipMoveController::step(double t_s, double dt_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                const Eigen::Vector3d& O_v_W, const TargetingJacobian& J,
                                const TipTissueMotion& tissue, bool integrate) noexcept {
  if (identifying_) {
    const double done_s = (3 * config_.identification.cycles + 1) * id_segment_s_;
    if (t_s - result_.t_request_s < done_s) return identification_step(t_s, dt_s, O_W, O_v_W, integrate);
    // The motion is over: J again, as for a new request (the robot where it is now).
    result_.identification_s = t_s - result_.t_request_s;
    const CommandStatus why = check_jacobian(request_, O_W, O_T, J);
    if (why != CommandStatus::kAccepted) {
      result_.refusal = why;
      TipStep out;
      out.outcome = MoveOutcome::kRefused;
      out.O_W_setpoint = O_W;
      out.O_T_setpoint = O_T;
      identifying_ = false;
      return out;
    }
    begin_move(t_s, O_W, O_T, J);
  }
  TipStep out;
  out.O_W_setpoint = O_W;
  out.O_T_setpoint = O_T;
  const double elapsed = t_s - result_.t_start_s;
  // The target: fixed, or carried by the breathing since the start of the move.
  Eigen::Vector3d target = result_.O_T_target;
  Eigen::Vector3d target_velocity = Eigen::Vector3d::Zero();
  const bool closed = result_.law == TipLaw::kClosedLoop;
  if (closed && result_.target_frame == TargetFrame::kTissue && tissue.modelled) {
    const double age = tissue.age_s;  // bounded by the supervisor
    const Eigen::Vector3d breathing = tissue.O_breathing_m + age * tissue.O_breathing_velocity_m_s;
    if (breathing.allFinite() && tissue.O_breathing_velocity_m_s.allFinite()) {
      if (!has_breathing_ref_) {
        breathing_ref_ = breathing;
        has_breathing_ref_ = true;
      }
      target += breathing - breathing_ref_;
      target_velocity = tissue.O_breathing_velocity_m_s;
    }
  }
  result_.O_T_target_end = target;
  const double tip_error = (target - O_T).norm();
  // The time it came within 0.5 mm for good: NaN while outside.
  if (tip_error > 0.5e-3)
    result_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  else if (std::isnan(result_.time_to_half_mm_s))
    result_.time_to_half_mm_s = elapsed;
  // Hysteresis for the closed loop: it sees T and corrects for J's error, so a
  // move J let start goes on while J stays above a fraction of the threshold
  // (the inverse clamped at the threshold all the while): estimator noise at
  // the threshold does not end it half-way. The open loop trusts J alone.
  const bool keeps_going =
      J.invertible ||
      (closed && J.smallest_singular_value >= config_.closed_loop_singular_value_ratio * config_.min_singular_value);
  if (!keeps_going) {
    out.outcome = MoveOutcome::kIllConditioned;
    return out;
  }
  // The travel bound: a wrong J must not drive W away (a status, never a fault).
  const double travel = (O_W - result_.O_W_start).norm();
  result_.wrist_travel_max_m = std::max(result_.wrist_travel_max_m, travel);
  if (!(travel <= config_.max_wrist_travel_m)) {
    out.outcome = MoveOutcome::kWristTravelLimit;
    return out;
  }
  bool within = false;
  if (!closed) {
    // Eq. 4 (or the rigid probe), re-solved when J changes.
    if (J.version != goal_J_version_) {
      goal_J_version_ = J.version;
      if (!open_loop_goal(result_.O_W_start, result_.O_T_start, result_.O_T_target, J, result_.O_W_goal)) {
        out.outcome = MoveOutcome::kIllConditioned;
        return out;
      }
    }
    // The goal trusts J alone: held to the step a move may start with, as well as to the travel bound.
    const double goal_bound = std::min(config_.max_wrist_step_m, config_.max_wrist_travel_m);
    if (!((result_.O_W_goal - result_.O_W_start).norm() <= goal_bound)) {
      out.outcome = MoveOutcome::kWristTravelLimit;
      return out;
    }
    wrist_setpoint_.set_goal(result_.O_W_goal);
    out.O_W_setpoint = wrist_setpoint_.step(dt_s);
    out.O_T_setpoint = result_.O_T_target;
    within = wrist_setpoint_.arrived() && (O_W - result_.O_W_goal).norm() <= request_.tolerance_m;
  } else {
    out.O_T_setpoint = tip_setpoint_.step(dt_s) + (target - result_.O_T_target);
    within = tip_setpoint_.arrived() && tip_error <= request_.tolerance_m;
  }
  dwell_s_ = within ? dwell_s_ + dt_s : 0.0;
  if (dwell_s_ >= config_.dwell_s) {
    out.outcome = MoveOutcome::kArrived;
    return out;
  }
  if (elapsed >= request_.timeout_s) {
    out.outcome = MoveOutcome::kTimeout;
    return out;
  }
  if (!closed) {
    out.O_force_at_W = wrist_law_.force(out.O_W_setpoint, wrist_setpoint_.velocity(), O_W, O_v_W, dt_s, integrate);
  } else {
    // Eq. 18: the tip error mapped to W by J^-1, PI on it, damping on the
    // velocity error; the desired velocity feeds the tissue's own motion
    // forward: v_W,d = J^-1 (v_T,d - v_d).
    Eigen::Vector3d v_T_desired = tip_setpoint_.velocity() + target_velocity;
    if (config_.tissue_feedforward && tissue.modelled && tissue.O_velocity_m_s.allFinite())
      v_T_desired -= tissue.O_velocity_m_s;
    // The W-space error held below half the following-error limit: a wrong J
    // saturates the law (and meets the travel bound) instead of faulting.
    Eigen::Vector3d e_W = J.O_J_inverse * (out.O_T_setpoint - O_T);
    const double e_norm = e_W.norm();
    if (e_norm > max_wrist_error_m_) e_W *= max_wrist_error_m_ / e_norm;
    const Eigen::Vector3d O_v_W_desired = J.O_J_inverse * v_T_desired;
    out.O_W_setpoint = O_W + e_W;
    out.O_force_at_W = tip_law_.force_from_error(e_W, O_v_W_desired - O_v_W, dt_s, integrate);
  }
  return out;
}

}  // namespace freewrist
