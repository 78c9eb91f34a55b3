// A simulated session through the CiA 402 stack: the Supervisor drives a
// Cia402Backend, whose frames cross an in-process CAN bus to the simulated
// drives around the arm physics. The batch run mirrors SimSession::run
// (same Trajectory, the same ground truth), so the two stacks compare row
// for row. Not real-time: a test and experiment harness.
#pragma once

#include <memory>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/hal/cia402/cia402_backend.hpp"
#include "freewrist/sim/cia402_drive_rig.hpp"
#include "freewrist/hal/cia402/in_process_bus.hpp"
#include "freewrist/sim/sim_session.hpp"

namespace freewrist {

/// The simulated CiA 402 stack: an in-process bus (two with [bus]
/// second_interface) counting bits at the configured bit rate and SYNC
/// period, the simulated drives around the arm physics on one port of each,
/// and the Cia402Backend on another. Call finish_period() after each tick
/// (the rig's SYNC bookkeeping and the buses' periods).
struct Cia402SimStack {
  /// Throws ConfigError; the configuration is also checked against `model`.
  Cia402SimStack(const Cia402Config& config, const SimBackendConfig& plant, const ApolloModel& model,
                 std::shared_ptr<WristEnvironment> environment, RigTiming timing = RigTiming::kEndOfPeriod);
  void finish_period() noexcept { rig.finish_period(); }
  void reset_bus_statistics() noexcept;

  InProcessCanBus bus;
  InProcessCanBus second_bus;  // used with [bus] second_interface only
  SimulatedDriveRig rig;
  InProcessCanPort& port;
  InProcessCanPort* second_port;
  Cia402Backend backend;
};

class Cia402SimSession {
 public:
  /// Throws ConfigError (the configuration is also checked against controller_model).
  Cia402SimSession(const Cia402Config& config = Cia402Config::apollo(), const SimBackendConfig& plant = SimBackendConfig{},
                   const ApolloModel& controller_model = ApolloModel{},
                   const ControllerConfig& controller_config = ControllerConfig{},
                   std::shared_ptr<WristEnvironment> environment = nullptr,
                   RigTiming timing = RigTiming::kEndOfPeriod);

  InProcessCanBus& bus(int index = 0) { return index == 0 ? stack_.bus : stack_.second_bus; }
  Cia402SimStack& stack() { return stack_; }
  SimulatedDriveRig& rig() { return stack_.rig; }
  Cia402Backend& backend() { return stack_.backend; }
  Supervisor& supervisor() { return supervisor_; }
  double time_s() const { return t_s_; }
  double period_s() const { return supervisor_.config().period_s; }

  /// The supervisor's enable/recover; the buses' statistics restart after them.
  CommandStatus enable();
  CommandStatus recover();

  /// As SimSession::run: external force at W empty, 1x3 or n_ticks x 3. Throws ConfigError.
  /// O_W_true / O_T_true are the physics at the tick's time (the state its read sampled
  /// with RigTiming::kEndOfPeriod), as SimSession records them. With kEndOfPeriod the
  /// period that ends at a tick was integrated at the previous tick's SYNC: a force
  /// profile row k acts over the same period as on SimSession, except at the first
  /// row of a run, which starts one period late.
  Trajectory run(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force);
  Trajectory run(Eigen::Index n_ticks);
  void run_into(Eigen::Index n_ticks, const Eigen::Ref<const MatrixX3dRowMajor>& O_external_force, Trajectory& out,
                Eigen::Index offset);
  /// One tick (supervisor, then the rig's period bookkeeping). Allocation-free.
  TickStatus tick() noexcept;
  /// Ticks until the supervisor is in FAULT, at most max_ticks; returns the
  /// number of ticks taken (the faulting tick included), or -1.
  long long ticks_until_fault(long long max_ticks) noexcept;

 private:
  Cia402SimStack stack_;
  Supervisor supervisor_;
  double t_s_ = 0.0;
  long long tick_index_ = 0;
};

}  // namespace freewrist
