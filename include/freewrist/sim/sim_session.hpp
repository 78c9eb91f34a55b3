// A simulated session: the SimBackend and the Supervisor that drives it,
// run for N ticks in C++ with the trajectories returned as arrays, so that
// experiments and tests never loop per tick in Python.
#pragma once

#include <memory>

#include <Eigen/Core>

#include "freewrist/linalg.hpp"

#include "freewrist/control/supervisor.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {


/// One row per tick (base frame, SI units): what the supervisor recorded, and
/// the simulator's ground truth.
/// The most ticks one batch call records (1000 s at 1 kHz, about 0.5 GB of
/// trajectory): a larger request is a ConfigError, not an out-of-memory abort.
inline constexpr Eigen::Index kMaxBatchTicks = 1'000'000;

struct Trajectory : TickRecords {
  MatrixX3dRowMajor O_W_true, O_T_true, O_external_force;

  /// n rows, 0 <= n <= kMaxBatchTicks (ConfigError otherwise).
  void resize(Eigen::Index n);
  /// Keeps the first n rows.
  void truncate(Eigen::Index n);
  /// Stores tick k. No allocation (the arrays are presized).
  void store(Eigen::Index k, const TickRecord& record, const Eigen::Vector3d& O_W_true,
             const Eigen::Vector3d& O_T_true, const Eigen::Vector3d& O_external_force) noexcept;
};

/// The checks of a batch run's arguments (SimSession, Cia402SimSession): the
/// force profile has 0, 1 or n_ticks rows and is finite, and out holds
/// offset + n_ticks rows. Throws ConfigError naming `owner`.
void check_run_arguments(const char* owner, Eigen::Index n_ticks,
                         const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force, const Trajectory& out,
                         Eigen::Index offset);

class SimSession {
 public:
  /// controller_model is what the controller believes; backend_config holds the
  /// "true" plant. environment == nullptr: free space.
  SimSession(const SimBackendConfig& backend_config, const ApolloModel& controller_model,
             const ControllerConfig& controller_config, std::shared_ptr<WristEnvironment> environment = nullptr);

  SimBackend& backend() { return backend_; }
  Supervisor& supervisor() { return supervisor_; }
  double time_s() const { return t_s_; }
  double period_s() const { return supervisor_.config().period_s; }

  CommandStatus enable() { return supervisor_.enable(t_s_); }
  /// A late tick: time advances by n periods without a tick (the loop stalled).
  void skip_ticks(Eigen::Index n) noexcept {
    if (n > 0) tick_index_ += n;
  }

  /// Runs n_ticks ticks. O_external_force: empty (keep the backend's current
  /// external force), 1x3 (constant) or n_ticks x 3 (one row per tick).
  /// Throws ConfigError for a wrong shape or a non-finite force.
  Trajectory run(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force);
  Trajectory run(Eigen::Index n_ticks);
  /// Runs until the current tip move ends (or max_ticks), returning only the ticks run.
  Trajectory run_until_move_ends(Eigen::Index max_ticks);
  /// The same into a caller's presized trajectory, from row `offset`.
  void run_into(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force,
                Trajectory& out, Eigen::Index offset);

 private:
  SimBackend backend_;
  Supervisor supervisor_;
  double t_s_ = 0.0;
  Eigen::Index tick_index_ = 0;
};

}  // namespace freewrist
