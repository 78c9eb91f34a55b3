#include "freewrist/sim/cia402_session.hpp"

#include <algorithm>
#include <string>

namespace freewrist {
namespace {

const Cia402Config& checked(const Cia402Config& config, const ApolloModel& model) {
  config.validate_against(model);
  return config;
}

}  // namespace

Cia402SimStack::Cia402SimStack(const Cia402Config& config, const SimBackendConfig& plant, const ApolloModel& model,
                               std::shared_ptr<WristEnvironment> environment, RigTiming timing)
    : rig(bus, checked(config, model), plant, std::move(environment), timing,
          config.bus_count() == 2 ? &second_bus : nullptr),
      port(bus.add_port(1024)),
      second_port(config.bus_count() == 2 ? &second_bus.add_port(1024) : nullptr),
      backend(config, port, second_port) {
  bus.set_bit_timing(config.bitrate, config.sync_period_s());
  if (second_port != nullptr) second_bus.set_bit_timing(config.bitrate, config.sync_period_s());
}

Cia402SimSession::Cia402SimSession(const Cia402Config& config, const SimBackendConfig& plant,
                                   const ApolloModel& controller_model, const ControllerConfig& controller_config,
                                   std::shared_ptr<WristEnvironment> environment, RigTiming timing)
    : stack_(config, plant, controller_model, std::move(environment), timing),
      supervisor_(stack_.backend, controller_model, controller_config) {}

CommandStatus Cia402SimSession::enable() {
  const CommandStatus status = supervisor_.enable(t_s_);
  stack_.reset_bus_statistics();  // the cycle's load from here on, not configuration's
  return status;
}

CommandStatus Cia402SimSession::recover() {
  const CommandStatus status = supervisor_.recover(t_s_);
  stack_.reset_bus_statistics();
  return status;
}

void Cia402SimStack::reset_bus_statistics() noexcept {
  bus.reset_statistics();
  second_bus.reset_statistics();
}

TickStatus Cia402SimSession::tick() noexcept {
  ++tick_index_;
  t_s_ = static_cast<double>(tick_index_) * period_s();
  const TickStatus status = supervisor_.tick(t_s_);
  stack_.finish_period();
  return status;
}

long long Cia402SimSession::ticks_until_fault(long long max_ticks) noexcept {
  for (long long k = 1; k <= max_ticks; ++k) {
    tick();
    if (supervisor_.mode() == Mode::kFault) return k;
  }
  return -1;
}

Trajectory Cia402SimSession::run(Eigen::Index n_ticks) { return run(n_ticks, MatrixX3dRowMajor(0, 3)); }

Trajectory Cia402SimSession::run(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force) {
  if (n_ticks < 0) throw ConfigError("Cia402SimSession.run: n_ticks must be >= 0");
  Trajectory out;
  out.resize(n_ticks);
  run_into(n_ticks, O_external_force, out, 0);
  return out;
}

void Cia402SimSession::run_into(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force,
                                Trajectory& out, Eigen::Index offset) {
  check_run_arguments("Cia402SimSession", n_ticks, O_external_force, out, offset);
  const Eigen::Index rows = O_external_force.rows();
  SimBackend& physics = stack_.rig.physics();
  for (Eigen::Index k = 0; k < n_ticks; ++k) {
    // With kEndOfPeriod this tick's SYNC runs the period that ends at the
    // next tick: it gets the next row's force (the period ending at this tick
    // ran at the previous tick's SYNC, with the force set then).
    const bool ahead = stack_.rig.timing() == RigTiming::kEndOfPeriod;
    if (rows == 1 || rows == n_ticks) {
      const Eigen::Index row = rows == 1 ? 0 : (ahead ? std::min(k + 1, n_ticks - 1) : k);
      physics.set_external_wrist_force(O_external_force.row(row).transpose());
    }
    // The ground truth at the tick's time: with kEndOfPeriod the SYNC of this
    // tick's write already runs the physics to the next tick, so take it before.
    Eigen::Vector3d W_true = physics.true_wrist_position(), T_true = physics.true_tip_position();
    tick();
    if (!ahead) {
      W_true = physics.true_wrist_position();
      T_true = physics.true_tip_position();
    }
    out.store(offset + k, supervisor_.last_tick(), W_true, T_true,
              rows == n_ticks && rows > 1 ? Eigen::Vector3d(O_external_force.row(k).transpose())
                                          : physics.external_wrist_force());
  }
}

}  // namespace freewrist
