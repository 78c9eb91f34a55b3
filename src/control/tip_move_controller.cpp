#include "freewrist/control/tip_move_controller.hpp"

#include <cmath>
#include <limits>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

TipMoveController::TipMoveController(const ControllerConfig& config)
    : config_(config.targeting),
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

CommandStatus TipMoveController::check_jacobian(const TipMoveRequest& request, const Eigen::Vector3d& O_T,
                                                const TargetingJacobian& J) const noexcept {
  if (!J.invertible) return CommandStatus::kRejectedIllConditioned;
  const Eigen::Vector3d wrist_step = J.O_J_inverse * (request.O_T_target - O_T);
  if (!(wrist_step.norm() <= config_.max_wrist_step_m)) return CommandStatus::kRejectedStepTooLarge;
  return CommandStatus::kAccepted;
}

void TipMoveController::start(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W,
                              const Eigen::Vector3d& O_T, const TargetingJacobian& J) noexcept {
  request_ = request;
  result_ = MoveResult{};
  result_.outcome = MoveOutcome::kActive;
  result_.law = request.law;
  result_.t_start_s = t_s;
  result_.O_T_start = O_T;
  result_.O_T_target = request.O_T_target;
  result_.O_W_start = O_W;
  result_.O_W_goal = O_W + J.O_J_inverse * (request.O_T_target - O_T);
  result_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  wrist_law_.reset();
  wrist_setpoint_.reset(O_W);
  if (request.law == TipLaw::kOpenLoop) wrist_setpoint_.set_goal(result_.O_W_goal);
  tip_setpoint_.reset(O_T);
  tip_setpoint_.set_goal(request.O_T_target);
  tip_law_.reset();
  dwell_s_ = 0.0;
}

void TipMoveController::end(MoveOutcome outcome, double t_s, const Eigen::Vector3d& O_T) noexcept {
  result_.outcome = outcome;
  result_.t_end_s = t_s;
  result_.O_T_end = O_T;
  result_.tip_error_m = (result_.O_T_target - O_T).norm();
}

TipStep TipMoveController::step(double t_s, double dt_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                const Eigen::Vector3d& O_v_W, const TargetingJacobian& J, bool integrate) noexcept {
  TipStep out;
  out.O_W_setpoint = O_W;
  out.O_T_setpoint = O_T;
  const double elapsed = t_s - result_.t_start_s;
  const double tip_error = (result_.O_T_target - O_T).norm();
  // The time it came within 0.5 mm for good: NaN while outside.
  if (tip_error > 0.5e-3)
    result_.time_to_half_mm_s = std::numeric_limits<double>::quiet_NaN();
  else if (std::isnan(result_.time_to_half_mm_s))
    result_.time_to_half_mm_s = elapsed;
  if (!J.invertible) {
    out.outcome = MoveOutcome::kIllConditioned;
    return out;
  }
  bool within = false;
  if (result_.law == TipLaw::kOpenLoop) {
    // Eq. 4, re-evaluated with the latest J.
    result_.O_W_goal = result_.O_W_start + J.O_J_inverse * (result_.O_T_target - result_.O_T_start);
    if (!((result_.O_W_goal - result_.O_W_start).norm() <= config_.max_wrist_step_m)) {
      out.outcome = MoveOutcome::kIllConditioned;
      return out;
    }
    wrist_setpoint_.set_goal(result_.O_W_goal);
    out.O_W_setpoint = wrist_setpoint_.step(dt_s);
    out.O_T_setpoint = result_.O_T_target;
    within = wrist_setpoint_.arrived() && (O_W - result_.O_W_goal).norm() <= request_.tolerance_m;
  } else {
    out.O_T_setpoint = tip_setpoint_.step(dt_s);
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
  if (result_.law == TipLaw::kOpenLoop) {
    out.O_force_at_W = wrist_law_.force(out.O_W_setpoint, wrist_setpoint_.velocity(), O_W, O_v_W, dt_s, integrate);
  } else {
    // Eq. 18: the tip error mapped to W by J^-1, PI on it, damping on the velocity error.
    const Eigen::Vector3d e_W = J.O_J_inverse * (out.O_T_setpoint - O_T);
    const Eigen::Vector3d O_v_W_desired = J.O_J_inverse * tip_setpoint_.velocity();
    out.O_W_setpoint = O_W + e_W;
    out.O_force_at_W = tip_law_.force_from_error(e_W, O_v_W_desired - O_v_W, dt_s, integrate);
  }
  return out;
}

}  // namespace freewrist
