// The supervisor: picks the control law for the operating mode and runs one
// tick of the 1 kHz loop:  backend.read -> kinematics (W, T, J_W) -> law ->
// safety filter -> backend.write.
//
// Modes (the paper's FREE / LOCKED / ADJUSTMENT, plus DISABLED and FAULT):
//   DISABLED --enable--> LOCKED (at the current W) <--> FREE <--> ADJUSTMENT
//   any enabled mode --(fault)--> FAULT --recover--> DISABLED
// Faults latch: only recover() leaves FAULT, after re-checking the backend and
// the state. The safe output (FAULT and DISABLED) is brakes on, zero torque.
//
// tick() allocates nothing, takes no lock, throws nothing; the other calls are
// made between ticks by the owner of the loop.
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/control/flight_recorder.hpp"
#include "freewrist/control/laws.hpp"
#include "freewrist/control/tick_record.hpp"
#include "freewrist/control/targeting.hpp"
#include "freewrist/estimation/estimator.hpp"
#include "freewrist/kinematics/insertion_frame.hpp"
#include "freewrist/hal/joint_backend.hpp"
#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

class Supervisor {
 public:
  /// The backend must outlive the supervisor. Throws ConfigError.
  Supervisor(JointBackend& backend, const ApolloModel& controller_model, const ControllerConfig& config);

  // ---- commands (between ticks) --------------------------------------------------
  /// Configure and activate the backend, read the state, release the brakes
  /// with the motors preloaded with gravity, and enter LOCKED at the current W.
  CommandStatus enable(double t_s);
  /// Brakes on, zero torque, backend deactivated; mode DISABLED.
  CommandStatus disable();
  /// FREE, LOCKED or ADJUSTMENT. LOCKED captures the current W and resets the
  /// integral; ADJUSTMENT starts its set-point at the current W.
  CommandStatus request_mode(Mode mode);
  /// Goal of W in ADJUSTMENT (reached with bounded speed and acceleration).
  CommandStatus set_wrist_goal(const Eigen::Vector3d& O_W_goal);
  /// Leave FAULT: the backend must recover and give a finite state; the
  /// supervisor then goes to DISABLED (enable() again to move).
  CommandStatus recover(double t_s);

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
  const TargetingWorkspace& workspace() const noexcept { return workspace_; }
  /// Start moving the tip to a target (ADJUSTMENT). Refused with a status,
  /// the robot then LOCKED where it is, for: no estimator, a target outside
  /// the workspace or non-finite, a J too ill-conditioned, a W step too large.
  CommandStatus start_tip_move(const TipMoveRequest& request);
  const MoveResult& move_result() const noexcept { return move_; }
  /// Why the last refused tip move was outside the workspace (kInside otherwise).
  WorkspaceCheck last_workspace_check() const noexcept { return last_workspace_check_; }
  bool move_active() const noexcept { return move_.outcome == MoveOutcome::kActive; }
  /// J in the base frame and its safe inverse (refreshed at each estimator update).
  const Eigen::Matrix3d& jacobian_in_base() const noexcept { return O_J_; }
  const Eigen::Matrix3d& jacobian_inverse_in_base() const noexcept { return O_J_inverse_; }
  std::uint64_t estimator_updates() const noexcept { return estimator_updates_; }
  /// True while the estimator is stale (targeting.estimator_stale_periods failed
  /// calls in a row) and targeting uses targeting.fallback_J.
  bool estimator_fallback() const noexcept {
    return estimator_failures_in_a_row_ > config_.targeting.estimator_stale_periods;
  }
  /// Ticks that came later than the watchdog's overrun tolerance, in total.
  std::uint64_t overruns() const noexcept { return overruns_; }
  /// The brakes were asked to engage and did not report engaged in time.
  bool brake_failure() const noexcept { return brake_failure_; }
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
  void update_kinematics() noexcept;
  void latch_fault(FaultCause cause) noexcept;
  void write_safe_output(double t_s, double dt_s, bool state_fresh) noexcept;
  FaultCause check_readings(double dt_s) const noexcept;
  void finish_tick(TickStatus status) noexcept;
  void capture_lock() noexcept;
  void refresh_jacobian() noexcept;
  void run_estimator() noexcept;
  void update_move(double t_s, double dt_s) noexcept;
  Eigen::Vector3d closed_loop_force(double dt_s, const Eigen::Vector3d& O_v_W, bool integrate) noexcept;
  void end_move(MoveOutcome outcome, double t_s) noexcept;
  CommandStatus refuse_move(CommandStatus why);

  JointBackend& backend_;
  ControllerConfig config_;
  Kinematics kinematics_;
  VelocityEstimator velocity_;
  VelocityEstimator drive_velocity_;  // the drives' reported velocity, filtered like velocity_
  WristImpedanceLaw impedance_;
  SafetyFilter safety_;
  SetpointGenerator setpoint_;

  Mode mode_ = Mode::kDisabled;
  FaultCause fault_ = FaultCause::kNone;
  JointState state_;
  TickRecord record_;
  ArmKinematics arm_;  // this tick's W, T, J_W and g(q)
  Eigen::Vector3d O_W_locked_ = Eigen::Vector3d::Zero();
  // estimation
  JacobianEstimator* estimator_ = nullptr;
  std::shared_ptr<JacobianEstimator> estimator_owner_;  // set only by the shared overload
  InsertionFrame frame_;
  int ticks_since_estimate_ = 0;
  std::uint64_t estimator_updates_ = 0;
  Eigen::Matrix3d O_J_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d O_J_inverse_ = Eigen::Matrix3d::Identity();
  bool J_invertible_ = true;
  int estimator_failures_in_a_row_ = 0;
  // monitoring
  Eigen::Matrix<double, 6, 1> q_previous_reading_ = Eigen::Matrix<double, 6, 1>::Zero();
  bool has_previous_reading_ = false;
  int brake_wait_ticks_ = 0;
  int velocity_mismatch_ticks_ = 0;
  bool brake_failure_ = false;
  // watchdog
  int overruns_in_a_row_ = 0;
  std::uint64_t overruns_ = 0;
  // tip targeting
  TargetingWorkspace workspace_;
  bool workspace_from_user_ = false;
  TipMoveRequest move_request_;
  MoveResult move_;
  SetpointGenerator tip_setpoint_;
  WristImpedanceLaw tip_law_;  // Eq. 18's PI + damping, on the tip error mapped to W
  double dwell_s_ = 0.0;
  WorkspaceCheck last_workspace_check_ = WorkspaceCheck::kInside;
  double t_last_ = 0.0;
  bool has_last_t_ = false;
  bool limited_last_tick_ = false;
  std::uint64_t tick_count_ = 0;
  FlightRecorder recorder_;  // last: its buffers are sized from config_
};

}  // namespace freewrist
