// The tip move of ADJUSTMENT (the paper's Eq. 4 and 18, docs/control.md):
// checks a request against the workspace and J, then, tick by tick, the
// set-points and the force at W of the move, its arrival (within tolerance
// for the dwell time) and every other way it ends. Beyond the paper: an
// identification motion before a move J would refuse, the W travel bound,
// the rigid-probe open loop, and the closed loop's feed-forward of the
// tissue's own motion and tissue-attached targets. The supervisor owns the
// modes: it starts a move in ADJUSTMENT and holds LOCKED where it ends.
// Every call but set_workspace() allocates nothing and throws nothing.
#pragma once

#include <cstdint>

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
  /// The smallest singular value of J is at least min_singular_value: a move may start.
  bool invertible = true;
  /// J's smallest singular value (NaN: not finite). A closed-loop move goes
  /// on while it stays >= closed_loop_singular_value_ratio * min_singular_value.
  double smallest_singular_value = 0.0;
  /// Incremented at every refresh (the open loop re-solves its goal then only).
  std::uint64_t version = 0;
};

/// The tissue's own motion d as the closed loop uses it (base frame): the
/// estimator's tissue_motion() at its last update.
struct TipTissueMotion {
  /// false: the estimator does not model d (or is stale): plain feedback.
  bool modelled = false;
  Eigen::Vector3d O_velocity_m_s = Eigen::Vector3d::Zero();            // d's velocity
  Eigen::Vector3d O_breathing_m = Eigen::Vector3d::Zero();             // the breathing part of d
  Eigen::Vector3d O_breathing_velocity_m_s = Eigen::Vector3d::Zero();  // its change over the last update
  /// Since that update (the supervisor caps it at two estimator periods): the
  /// breathing is extrapolated over it.
  double age_s = 0.0;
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
  /// J for this request from W and T now: invertible, and the W step (the
  /// open loop's model; J^-1 (T_d - T) for the closed loop) no longer than
  /// max_wrist_step_m. kAccepted or the refusal.
  CommandStatus check_jacobian(const TipMoveRequest& request, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                               const TargetingJacobian& J) const noexcept;
  /// True when an identification motion may lift this refusal of check_jacobian().
  bool identification_may_help(CommandStatus refusal) const noexcept;
  /// Starts a move both checks accepted, from W and T now.
  void start(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
             const TargetingJacobian& J) noexcept;
  /// Starts the identification motion of a request check_jacobian() refused
  /// (the request alone accepted): W's set-point makes out-and-back
  /// excursions of identification.amplitude_m along O_axes' columns 0, 2, 1
  /// (the insertion frame's x, z, y in the base frame), then holds one
  /// excursion's time; the move then starts if J accepts it, else ends kRefused.
  void start_identification(const TipMoveRequest& request, double t_s, const Eigen::Vector3d& O_W,
                            const Eigen::Matrix3d& O_axes) noexcept;
  bool identifying() const noexcept { return active() && identifying_; }

  // ---- the real-time cycle (ADJUSTMENT, move active) --------------------------------
  /// O_W, O_T and O_v_W measured this tick; integrate = false freezes the
  /// laws' integrals (the safety filter limited the last output).
  TipStep step(double t_s, double dt_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
               const Eigen::Vector3d& O_v_W, const TargetingJacobian& J, const TipTissueMotion& tissue,
               bool integrate) noexcept;
  /// The open loop's goal of W for a target from W_0, T_0 (OpenLoopModel; the
  /// rigid model falls back to Eq. 4 where it has no solution); false if not
  /// finite. O_W_goal_io: in, the initial guess (not finite: Eq. 4's); out, the goal.
  bool open_loop_goal(const Eigen::Vector3d& O_W0, const Eigen::Vector3d& O_T0, const Eigen::Vector3d& O_T_target,
                      const TargetingJacobian& J, Eigen::Vector3d& O_W_goal_io) const noexcept;
  /// Ends the move (from step()'s outcome, or a fault, a mode change, disable()).
  void end(MoveOutcome outcome, double t_s, const Eigen::Vector3d& O_T) noexcept;
  /// An estimator update was applied (counted in the result while a move is active).
  void count_estimator_update() noexcept {
    if (active()) ++result_.estimator_updates;
  }

  bool active() const noexcept { return result_.outcome == MoveOutcome::kActive; }
  const MoveResult& result() const noexcept { return result_; }

 private:
  /// The request and the fresh result that both ways of starting a move share.
  void open_request(const TipMoveRequest& request, double t_s) noexcept;
  void begin_move(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                  const TargetingJacobian& J) noexcept;
  TipStep identification_step(double t_s, double dt_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_v_W,
                              bool integrate) noexcept;

  TargetingConfig config_;
  double max_wrist_error_m_;  // the closed loop's |J^-1 e_T| bound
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
  std::uint64_t goal_J_version_ = 0;  // the J the open loop's goal was solved with
  // identification motion
  bool identifying_ = false;
  Eigen::Vector3d id_W0_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d id_axes_ = Eigen::Matrix3d::Identity();
  double id_segment_s_ = 0.0;  // one out-and-back excursion
  // tissue-attached target: the breathing when the move started
  bool has_breathing_ref_ = false;
  Eigen::Vector3d breathing_ref_ = Eigen::Vector3d::Zero();
};

}  // namespace freewrist
