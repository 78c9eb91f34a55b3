// The operating modes, fault causes and statuses of the supervisor, and the
// record of one tick (what the loop saw and did), shared by the supervisor,
// the flight recorder and the session's trajectories.
#pragma once

#include <Eigen/Core>

#include "freewrist/control/targeting.hpp"
#include "freewrist/linalg.hpp"

namespace freewrist {

enum class Mode : int {
  kDisabled = 0,
  kFree = 1,        // gravity compensation only: the clinician moves the probe
  kLocked = 2,      // impedance at W around the captured set-point
  kAdjustment = 3,  // the robot moves W itself along a smooth set-point
  kFault = 4,
};

enum class FaultCause : int {
  kNone = 0,
  kBackendReadError = 1,
  kBackendWriteError = 2,
  kNonFiniteState = 3,
  kNonFiniteCommand = 4,
  kClockNotMonotonic = 5,
  kWatchdog = 6,        // a tick came too late, or too many overruns in a row
  kEncoderJump = 7,     // a reading moved more than v_max dt + margin in one tick
  kVelocityLimit = 8,   // a motorised joint faster than its limit
  kFollowingError = 9,  // W too far from its set-point (LOCKED, ADJUSTMENT)
  kBrakeFailure = 10,   // the brakes did not report engaged in time
  kEncoderMismatch = 11,  // the position readings disagree with the drives' velocity (a stuck signal)
};

enum class CommandStatus : int {
  kAccepted = 0,
  kRejectedInFault = 1,     // recover() first
  kRejectedDisabled = 2,    // enable() first
  kRejectedInvalid = 3,     // not a mode you can request, or a non-finite target
  kBackendError = 4,        // the backend refused a lifecycle step
  kRejectedNoEstimator = 5,       // a tip move needs an attached estimator of J
  kRejectedOutsideWorkspace = 6,  // the tip target is outside the workspace (or non-finite)
  kRejectedIllConditioned = 7,    // J is too ill-conditioned to invert safely
  kRejectedStepTooLarge = 8,      // J^-1 would send W further than max_wrist_step_m
};

enum class TickStatus : int {
  kOk = 0,
  kLimited = 1,   // the safety filter saturated or rate-limited the law
  kDisabled = 2,  // nothing commanded
  kFault = 3,     // in FAULT: the safe output
};

const char* to_string(Mode mode);
const char* to_string(FaultCause cause);
const char* to_string(CommandStatus status);
const char* to_string(TickStatus status);

/// Everything one tick saw and did (base frame).
struct TickRecord {
  double t_s = 0.0;
  Mode mode = Mode::kDisabled;
  FaultCause fault = FaultCause::kNone;
  TickStatus status = TickStatus::kDisabled;
  Eigen::Vector3d q_active = Eigen::Vector3d::Zero();
  Eigen::Vector3d qd_filtered = Eigen::Vector3d::Zero();
  Eigen::Vector3d q_passive = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_T = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_W_setpoint = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_T_setpoint = Eigen::Vector3d::Zero();   // closed-loop tip set-point (else T)
  Eigen::Vector3d O_force_at_W = Eigen::Vector3d::Zero();   // the law's Cartesian force
  Eigen::Vector3d tau_requested = Eigen::Vector3d::Zero();  // before the safety filter
  Eigen::Vector3d tau_command = Eigen::Vector3d::Zero();    // what was written
  Eigen::Matrix3d I_J = Eigen::Matrix3d::Identity();        // the J targeting uses (insertion frame)
  bool estimator_fallback = false;                          // stale estimator: the fixed model is in use
  bool brakes_engaged = true;                               // brake feedback of the backend
  bool brake_failure = false;                               // asked to engage, did not in time
  MoveOutcome move = MoveOutcome::kNone;                    // of the current / last tip move
};

/// TickRecords in columns, one row per tick (the flight recorder's contents
/// and the base of a session's Trajectory). Enums and flags as int.
struct TickRecords {
  Eigen::VectorXd t_s;
  Eigen::VectorXi mode, fault, status, move;
  Eigen::VectorXi estimator_fallback, brakes_engaged, brake_failure;  // 0 / 1
  MatrixX3dRowMajor q_active, qd_filtered, q_passive;
  MatrixX3dRowMajor O_W, O_T, O_W_setpoint, O_T_setpoint, O_force_at_W;
  MatrixX3dRowMajor tau_requested, tau_command;
  Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> I_J;  // row-major 3x3 per row

  void resize(Eigen::Index n);
  /// Keeps the first n rows.
  void truncate(Eigen::Index n);
  Eigen::Index size() const { return t_s.size(); }
  /// Stores tick k. No allocation (the arrays are presized).
  void store(Eigen::Index k, const TickRecord& record) noexcept;
};

}  // namespace freewrist
