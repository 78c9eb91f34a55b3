// The tip move of ADJUSTMENT (the paper's Eq. 4 and 18, docs/control.md):
// checks a request against the workspace and J, then, tick by tick, the
// set-points and the force at W of the move, its arrival (within tolerance
// for the dwell time) and every other way it ends. The supervisor owns the
// modes: it starts a move in ADJUSTMENT and holds LOCKED where it ends.
// Every call but set_workspace() allocates nothing and throws nothing.
#pragma once

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/control/laws.hpp"
#include "freewrist/control/modes.hpp"
#include "freewrist/control/targeting.hpp"

namespace freewrist {

/// J as targeting uses it (base frame), with its safe inverse; refreshed by
/// the supervisor at each estimator update.
struct TargetingJacobian {
  Eigen::Matrix3d O_J = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d O_J_inverse = Eigen::Matrix3d::Identity();
  /// The smallest singular value of J is at least min_singular_value.
  bool invertible = true;
};

/// One tick of a move.
struct TipStep {
  /// kActive while the move goes on; otherwise how it ended this tick (the
  /// supervisor then holds LOCKED, and the force below is not used).
  MoveOutcome outcome = MoveOutcome::kActive;
  Eigen::Vector3d O_force_at_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_W_setpoint = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_T_setpoint = Eigen::Vector3d::Zero();  // the closed loop's tip set-point (open loop: the target)
};

class TipMoveController {
 public:
  /// The config is validated by its owner.
  explicit TipMoveController(const ControllerConfig& config);

  // ---- the workspace (between ticks) ------------------------------------------------
  /// Throws ConfigError for an invalid workspace. Kept over enable().
  void set_workspace(const TargetingWorkspace& workspace);
  /// At enable(): the paper's cone around the probe as it is now (apex at the
  /// nominal orifice, no tip mobility limit), unless set_workspace() was called.
  void place_default_workspace(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T);
  const TargetingWorkspace& workspace() const noexcept { return workspace_; }
  /// Why the last refused request was outside the workspace (kInside otherwise).
  WorkspaceCheck last_workspace_check() const noexcept { return last_workspace_check_; }

  // ---- starting a move (between ticks) -----------------------------------------------
  /// The request alone: an estimator, finite target, tolerance > 0 and
  /// timeout > 0, the target inside the workspace. kAccepted or the refusal.
  CommandStatus check_request(const TipMoveRequest& request, bool has_estimator) noexcept;
  /// J for this request from the tip at O_T: invertible, and J^-1 (T_d - T)
  /// no longer than max_wrist_step_m. kAccepted or the refusal.
  CommandStatus check_jacobian(const TipMoveRequest& request, const Eigen::Vector3d& O_T,
                               const TargetingJacobian& J) const noexcept;
  /// Starts a move both checks accepted, from W and T now.
  void start(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
             const TargetingJacobian& J) noexcept;

  // ---- the real-time cycle (ADJUSTMENT, move active) --------------------------------
  /// O_W, O_T and O_v_W measured this tick; integrate = false freezes the
  /// laws' integrals (the safety filter limited the last output).
  TipStep step(double t_s, double dt_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
               const Eigen::Vector3d& O_v_W, const TargetingJacobian& J, bool integrate) noexcept;
  /// Ends the move (from step()'s outcome, or a fault, a mode change, disable()).
  void end(MoveOutcome outcome, double t_s, const Eigen::Vector3d& O_T) noexcept;
  /// An estimator update was applied (counted in the result while a move is active).
  void count_estimator_update() noexcept {
    if (active()) ++result_.estimator_updates;
  }

  bool active() const noexcept { return result_.outcome == MoveOutcome::kActive; }
  const MoveResult& result() const noexcept { return result_; }

 private:
  TargetingConfig config_;
  TargetingWorkspace workspace_;
  bool workspace_from_user_ = false;
  WorkspaceCheck last_workspace_check_ = WorkspaceCheck::kInside;
  TipMoveRequest request_;
  MoveResult result_;
  SetpointGenerator wrist_setpoint_;  // open loop: W toward Eq. 4's goal (ADJUSTMENT's limits)
  WristImpedanceLaw wrist_law_;       // open loop: the impedance law at W (LOCKED's gains)
  SetpointGenerator tip_setpoint_;    // closed loop: the smooth tip set-point T_d(t)
  WristImpedanceLaw tip_law_;         // closed loop: Eq. 18's PI + damping on the tip error mapped to W
  double dwell_s_ = 0.0;
};

}  // namespace freewrist
