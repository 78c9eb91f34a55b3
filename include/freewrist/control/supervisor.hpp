// The supervisor: the mode machine of the 1 kHz loop. One tick reads the
// backend, runs the SafetyMonitor's checks, the law of the mode (or the
// TipMoveController's move), the safety filter, and writes:
//
//   read -> monitor -> law -> safety filter -> write
//
// Modes (the paper's FREE / LOCKED / ADJUSTMENT, plus DISABLED and FAULT):
//   DISABLED --enable--> LOCKED (at the current W) <--> FREE <--> ADJUSTMENT
//   any enabled mode --(fault)--> FAULT --recover--> DISABLED
// Faults latch: only recover() leaves FAULT, after re-checking the backend and
// the state. The safe output (FAULT and DISABLED) is brakes on, zero torque.
//
// tick() allocates nothing, takes no lock, throws nothing; the other calls are
// made between ticks by the owner of the loop and throw nothing either (a
// backend that throws is a status), but for the configuration-time ones that
// say ConfigError.
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/control/flight_recorder.hpp"
#include "freewrist/control/laws.hpp"
#include "freewrist/control/modes.hpp"
#include "freewrist/control/safety_monitor.hpp"
#include "freewrist/control/targeting.hpp"
#include "freewrist/control/tick_record.hpp"
#include "freewrist/control/tip_move_controller.hpp"
#include "freewrist/estimation/estimator.hpp"
#include "freewrist/kinematics/insertion_frame.hpp"
#include "freewrist/hal/joint_backend.hpp"
#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

/// How far past a joint's limit enable() still trusts a reading: a joint
/// resting on its mechanical stop reads a few mrad beyond the limit (the
/// simulated stops: under 3 mrad on impact).
inline constexpr double kJointRangeMarginRad = 0.01;

class Supervisor {
 public:
  /// The backend must outlive the supervisor. Throws ConfigError.
  Supervisor(JointBackend& backend, const ApolloModel& controller_model, const ControllerConfig& config);

  // ---- commands (between ticks) --------------------------------------------------
  /// Configure and activate the backend, read the state, release the brakes
  /// with the motors preloaded with gravity, and enter LOCKED at the current W.
  /// A backend that fails or throws is kBackendError (brakes on, DISABLED):
  /// safe to call from a noexcept loop. A joint reading outside the joint's
  /// range (ApolloModel::joint_limits, widened by kJointRangeMarginRad) is
  /// kRejectedJointOutOfRange, brakes on, DISABLED: an encoder a turn off (or
  /// a wrong offset) is not trusted to drive torque.
  CommandStatus enable(double t_s) noexcept;
  /// Brakes on, zero torque, backend deactivated; mode DISABLED.
  CommandStatus disable() noexcept;
  /// FREE, LOCKED or ADJUSTMENT. LOCKED captures the current W and resets the
  /// integral; ADJUSTMENT starts its set-point at the current W.
  CommandStatus request_mode(Mode mode) noexcept;
  /// Goal of W in ADJUSTMENT (reached with bounded speed and acceleration).
  CommandStatus set_wrist_goal(const Eigen::Vector3d& O_W_goal) noexcept;
  /// Leave FAULT: the backend must recover and give a finite state; the
  /// supervisor then goes to DISABLED (enable() again to move).
  CommandStatus recover(double t_s) noexcept;

  // ---- estimation and tip targeting (configuration / between ticks) ----------------
  /// The estimator of J (insertion frame) updated every targeting.estimator_decimation
  /// ticks in the enabled modes; nullptr detaches. It must outlive its attachment.
  void attach_estimator(JacobianEstimator* estimator) noexcept;
  /// The same, the supervisor sharing the estimator's ownership (for Python).
  void attach_estimator(std::shared_ptr<JacobianEstimator> estimator) noexcept;
  JacobianEstimator* estimator() const noexcept { return estimator_; }
  /// The frame the estimator works in; enable() captures it from the probe
  /// (insertion_frame_from_probe). Changing it restarts the estimator's sequence.
  void set_insertion_frame(const InsertionFrame& frame) noexcept;
  /// The insertion frame of the probe as it is now (y along W -> T).
  void capture_insertion_frame();
  const InsertionFrame& insertion_frame() const noexcept { return frame_; }
  /// Where tip targets may be. Default (and at each enable()): the paper's
  /// 40 deg cone around the probe with its apex at the nominal orifice, no tip
  /// mobility limit. Throws ConfigError for an invalid workspace.
  void set_workspace(const TargetingWorkspace& workspace);
  const TargetingWorkspace& workspace() const noexcept { return tip_.workspace(); }
  /// Start moving the tip to a target (ADJUSTMENT). Refused with a status,
  /// the robot then LOCKED where it is, for: no estimator, a target outside
  /// the workspace or non-finite, a J too ill-conditioned, a W step too large.
  /// The last two only with targeting.identification off: otherwise the move
  /// is accepted, starts with the identification motion, and is then either
  /// made or ends kRefused (move_result().refusal says why).
  CommandStatus start_tip_move(const TipMoveRequest& request) noexcept;
  const MoveResult& move_result() const noexcept { return tip_.result(); }
  /// Why the last refused tip move was outside the workspace (kInside otherwise).
  WorkspaceCheck last_workspace_check() const noexcept { return tip_.last_workspace_check(); }
  bool move_active() const noexcept { return tip_.active(); }
  /// J in the base frame and its safe inverse (refreshed at each estimator update).
  const Eigen::Matrix3d& jacobian_in_base() const noexcept { return J_.O_J; }
  const Eigen::Matrix3d& jacobian_inverse_in_base() const noexcept { return J_.O_J_inverse; }
  /// The tissue's own motion the closed loop feeds forward (base frame; modelled = false
  /// when the estimator models none or is stale).
  const TipTissueMotion& tissue_motion() const noexcept { return tissue_; }
  std::uint64_t estimator_updates() const noexcept { return estimator_updates_; }
  /// True while the estimator is stale: its last targeting.estimator_stale_periods
  /// calls all failed (REJECTED or REVERTED). Targeting then uses
  /// targeting.fallback_J, until a call that does not fail (UPDATED, SKIPPED,
  /// PRIMED: the estimate is kept up again, or merely has nothing to learn).
  bool estimator_fallback() const noexcept {
    return estimator_failures_in_a_row_ >= config_.targeting.estimator_stale_periods;
  }
  /// Ticks that came later than the watchdog's overrun tolerance, in total.
  std::uint64_t overruns() const noexcept { return monitor_.overruns(); }
  /// The brakes were asked to engage and did not report engaged in time.
  bool brake_failure() const noexcept { return monitor_.brake_failure(); }
  /// The last ticks, and their frozen copy at the first FAULT since recover().
  const FlightRecorder& flight_recorder() const noexcept { return recorder_; }

  // ---- the real-time cycle -------------------------------------------------------
  TickStatus tick(double t_s) noexcept;

  Mode mode() const noexcept { return mode_; }
  FaultCause fault_cause() const noexcept { return fault_; }
  const TickRecord& last_tick() const noexcept { return record_; }
  const JointState& last_state() const noexcept { return state_; }
  const ControllerConfig& config() const noexcept { return config_; }
  const WristImpedanceLaw& impedance() const noexcept { return impedance_; }
  const SetpointGenerator& setpoint() const noexcept { return setpoint_; }
  std::uint64_t tick_count() const noexcept { return tick_count_; }

 private:
  bool state_is_finite() const noexcept;
  bool joints_within_range() const noexcept;
  bool start_frames() noexcept;
  // the steps of tick()
  TickStatus tick_disabled(double t_s) noexcept;
  bool read_and_check(double t_s, double dt_s) noexcept;
  bool read_in_fault(double t_s, double dt_s) noexcept;
  Eigen::Vector3d law(double t_s, double dt_s) noexcept;
  TickStatus filter_and_write(double t_s, double dt_s) noexcept;
  void write_safe_output(double t_s, double dt_s, bool state_fresh) noexcept;
  void finish_tick(TickStatus status) noexcept;
  void update_kinematics() noexcept;
  void latch_fault(FaultCause cause) noexcept;
  void capture_lock() noexcept;
  void refresh_jacobian() noexcept;
  void refresh_tissue_motion() noexcept;
  void run_estimator() noexcept;
  void end_move(MoveOutcome outcome, double t_s) noexcept;
  CommandStatus refuse_move(CommandStatus why) noexcept;

  JointBackend& backend_;
  ControllerConfig config_;
  Kinematics kinematics_;
  VelocityEstimator velocity_;
  WristImpedanceLaw impedance_;  // LOCKED and ADJUSTMENT
  SafetyFilter safety_;
  SetpointGenerator setpoint_;   // ADJUSTMENT's W set-point
  SafetyMonitor monitor_;
  TipMoveController tip_;

  Mode mode_ = Mode::kDisabled;
  FaultCause fault_ = FaultCause::kNone;
  JointState state_;
  TickRecord record_;
  ArmKinematics arm_;  // this tick's W, T, J_W and g(q)
  Eigen::Vector3d O_W_locked_ = Eigen::Vector3d::Zero();
  double t_last_ = 0.0;
  bool has_last_t_ = false;
  bool limited_last_tick_ = false;
  std::uint64_t tick_count_ = 0;
  // estimation
  JacobianEstimator* estimator_ = nullptr;
  std::shared_ptr<JacobianEstimator> estimator_owner_;  // set only by the shared overload
  InsertionFrame frame_;
  int ticks_since_estimate_ = 0;
  std::uint64_t estimator_updates_ = 0;
  int estimator_failures_in_a_row_ = 0;
  TargetingJacobian J_;
  TipTissueMotion tissue_;  // the estimator's d in the base frame, at its last update
  FlightRecorder recorder_;  // last: its buffers are sized from config_
};

}  // namespace freewrist
