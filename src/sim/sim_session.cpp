#include "freewrist/sim/sim_session.hpp"

#include <string>

namespace freewrist {

void check_run_arguments(const char* owner, Eigen::Index n_ticks,
                         const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force, const Trajectory& out,
                         Eigen::Index offset) {
  const std::string who(owner);
  const Eigen::Index rows = O_external_force.rows();
  if (rows != 0 && rows != 1 && rows != n_ticks)
    throw ConfigError(who + ".run: external force must have 0, 1 or n_ticks (" + std::to_string(n_ticks) +
                      ") rows, got " + std::to_string(rows));
  if (!O_external_force.allFinite()) throw ConfigError(who + ".run: external force must be finite");
  if (offset < 0 || offset + n_ticks > out.size())
    throw ConfigError(who + ".run_into: the trajectory is too short for offset + n_ticks");
}

void Trajectory::resize(Eigen::Index n) {
  if (n < 0 || n > kMaxBatchTicks)
    throw ConfigError("n_ticks: must be in [0, " + std::to_string(kMaxBatchTicks) +
                      "] per batch call (1000 s at 1 kHz; run in several calls), got " + std::to_string(n));
  TickRecords::resize(n);
  for (MatrixX3dRowMajor* m : {&O_W_true, &O_T_true, &O_external_force}) m->resize(n, 3);
}

void Trajectory::truncate(Eigen::Index n) {
  if (n >= size()) return;
  TickRecords::truncate(n);
  for (MatrixX3dRowMajor* m : {&O_W_true, &O_T_true, &O_external_force}) m->conservativeResize(n, 3);
}

void Trajectory::store(Eigen::Index k, const TickRecord& r, const Eigen::Vector3d& W_true,
                       const Eigen::Vector3d& T_true, const Eigen::Vector3d& f_external) noexcept {
  TickRecords::store(k, r);
  O_W_true.row(k) = W_true.transpose();
  O_T_true.row(k) = T_true.transpose();
  O_external_force.row(k) = f_external.transpose();
}

SimSession::SimSession(const SimBackendConfig& backend_config, const ApolloModel& controller_model,
                       const ControllerConfig& controller_config, std::shared_ptr<WristEnvironment> environment)
    : backend_(backend_config, std::move(environment)), supervisor_(backend_, controller_model, controller_config) {}

Trajectory SimSession::run(Eigen::Index n_ticks) { return run(n_ticks, MatrixX3dRowMajor(0, 3)); }

Trajectory SimSession::run(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force) {
  if (n_ticks < 0) throw ConfigError("SimSession.run: n_ticks must be >= 0");
  Trajectory out;
  out.resize(n_ticks);
  run_into(n_ticks, O_external_force, out, 0);
  return out;
}

Trajectory SimSession::run_until_move_ends(Eigen::Index max_ticks) {
  if (max_ticks < 0) throw ConfigError("SimSession.run_until_move_ends: max_ticks must be >= 0");
  Trajectory full;
  full.resize(max_ticks);
  const MatrixX3dRowMajor keep(0, 3);
  Eigen::Index done = 0;
  while (done < max_ticks && supervisor_.move_active()) {
    run_into(1, keep, full, done);
    ++done;
  }
  full.truncate(done);
  return full;
}

void SimSession::run_into(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force,
                          Trajectory& out, Eigen::Index offset) {
  check_run_arguments("SimSession", n_ticks, O_external_force, out, offset);
  const Eigen::Index rows = O_external_force.rows();
  const double dt = period_s();
  for (Eigen::Index k = 0; k < n_ticks; ++k) {
    if (rows == 1 || rows == n_ticks)
      backend_.set_external_wrist_force(O_external_force.row(rows == 1 ? 0 : k).transpose());
    ++tick_index_;
    // Time from the tick count, so that long runs do not accumulate rounding.
    t_s_ = static_cast<double>(tick_index_) * dt;
    supervisor_.tick(t_s_);
    out.store(offset + k, supervisor_.last_tick(), backend_.true_wrist_position(), backend_.true_tip_position(),
              backend_.external_wrist_force());
  }
}

}  // namespace freewrist
