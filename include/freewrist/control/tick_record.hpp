// The record of one tick (what the loop saw and did), shared by the
// supervisor, the flight recorder and the session's trajectories.
#pragma once

#include <Eigen/Core>

#include "freewrist/control/modes.hpp"
#include "freewrist/control/targeting.hpp"
#include "freewrist/linalg.hpp"

namespace freewrist {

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
