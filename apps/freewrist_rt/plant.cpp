#include "plant.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "freewrist/hal/cia402/cia402_backend.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/hal/cia402/socketcan_transport.hpp"
#include "freewrist/sim/cia402_session.hpp"
#include "freewrist/sim/hand_guide.hpp"

namespace freewrist {
namespace {

class SimPlant final : public RtPlant {
 public:
  SimPlant(const SimBackendConfig& config, std::shared_ptr<WristEnvironment> environment)
      : backend_(config, std::move(environment)) {}
  std::string name() const override { return "sim"; }
  JointBackend& backend() noexcept override { return backend_; }
  bool set_external_force(const Eigen::Vector3d& f) noexcept override {
    backend_.set_external_wrist_force(f);
    return true;
  }

 private:
  SimBackend backend_;
};

class Cia402SimPlant final : public RtPlant {
 public:
  Cia402SimPlant(const Cia402Config& config, const SimBackendConfig& plant, std::shared_ptr<WristEnvironment> env)
      : stack_(config, plant, plant.plant_model, std::move(env)) {}
  std::string name() const override { return "cia402-sim"; }
  JointBackend& backend() noexcept override { return stack_.backend; }
  void after_tick() noexcept override {
    stack_.finish_period();
    // The cycle's load from the first period the backend runs in: not configuration's.
    if (!measuring_ && stack_.backend.lifecycle_state() == LifecycleState::kActive) {
      stack_.reset_bus_statistics();
      measuring_ = true;
    }
  }
  bool set_external_force(const Eigen::Vector3d& f) noexcept override {
    stack_.rig.physics().set_external_wrist_force(f);
    return true;
  }
  std::string bus_report() const override {
    std::string out = "  CAN bus load measured per SYNC period (exact stuffing; the same frames with worst-case stuffing):\n";
    const Cia402Config& c = stack_.backend.config();
    for (int b = 0; b < c.bus_count(); ++b) {
      const InProcessCanBus& bus = b == 0 ? stack_.bus : stack_.second_bus;
      const InProcessCanBus::Statistics& st = bus.statistics();
      const double cap = bus.capacity_bits_per_period();
      char line[320];
      std::snprintf(line, sizeof line,
                    "    %s: %llu periods, mean %.1f bits (%.1f %%), max %.0f (%.1f %%); worst-case stuffing mean %.1f "
                    "(%.1f %%), max %.0f (%.1f %%); late cyclic frames %llu, late %llu, dropped %llu\n",
                    c.interface_of(b).c_str(), static_cast<unsigned long long>(st.periods), st.mean_bits,
                    100.0 * st.mean_bits / cap, st.max_bits, 100.0 * st.max_bits / cap, st.mean_worst_bits,
                    100.0 * st.mean_worst_bits / cap, st.max_worst_bits, 100.0 * st.max_worst_bits / cap,
                    static_cast<unsigned long long>(st.late_cyclic_frames),
                    static_cast<unsigned long long>(st.late_frames), static_cast<unsigned long long>(st.dropped_frames));
      out += line;
    }
    return out;
  }

 private:
  Cia402SimStack stack_;
  bool measuring_ = false;
};

class Cia402CanPlant final : public RtPlant {
 public:
  Cia402CanPlant(const Cia402Config& config, const std::string& interface_name)
      : transport_(interface_name),
        second_(config.bus_count() == 2 ? std::make_unique<SocketCanTransport>(config.second_interface) : nullptr),
        backend_(config, transport_, second_.get()),
        interface_(interface_name) {}
  std::string name() const override { return "cia402:" + interface_; }
  JointBackend& backend() noexcept override { return backend_; }

 private:
  SocketCanTransport transport_;
  std::unique_ptr<SocketCanTransport> second_;  // [bus] second_interface
  Cia402Backend backend_;
  std::string interface_;
};

}  // namespace

std::unique_ptr<RtPlant> make_plant(const std::string& backend, const SimBackendConfig& plant,
                                    std::shared_ptr<WristEnvironment> environment, const Cia402Config& cia402) {
  if (backend == "sim") return std::make_unique<SimPlant>(plant, std::move(environment));
  if (backend == "cia402-sim") return std::make_unique<Cia402SimPlant>(cia402, plant, std::move(environment));
  const std::string prefix = "cia402:";
  if (backend.compare(0, prefix.size(), prefix) == 0) {
    const std::string interface_name = backend.substr(prefix.size());
    if (interface_name.empty()) throw ConfigError("backend: 'cia402:' needs a CAN interface, e.g. cia402:can0");
    cia402.validate();
    Cia402Config config = cia402;
    config.interface = interface_name;
    return std::make_unique<Cia402CanPlant>(config, interface_name);
  }
  throw ConfigError("backend: unknown '" + backend + "' (expected sim, cia402-sim or cia402:<can-interface>)");
}

bool is_simulated_backend(const std::string& backend) { return backend == "sim" || backend == "cia402-sim"; }

std::shared_ptr<WristEnvironment> with_hand(const SessionScript& script, std::shared_ptr<WristEnvironment> environment,
                                            const Eigen::Vector3d& O_W_start) {
  if (!script.hand) return environment;
  const HandStroke& hand = *script.hand;
  if (!environment) environment = std::make_shared<FreeSpaceEnvironment>(NominalPose::probe_axis_in_base());
  constexpr double kPathPeriod = 0.01;
  const double length = std::max(kPathPeriod, hand.end_s - hand.start_s);
  const auto rows = static_cast<Eigen::Index>(std::ceil(length / kPathPeriod)) + 1;
  PathRows path(rows, 3);
  for (Eigen::Index k = 0; k < rows; ++k) {
    const double phase = std::min(1.0, static_cast<double>(k) * kPathPeriod / length);
    path.row(k) = (O_W_start + 0.5 * (1.0 - std::cos(2.0 * kPi * phase)) * hand.O_offset_m).transpose();
  }
  HandGrip grip;
  grip.release_at_end = true;  // then the robot holds the probe alone
  return std::make_shared<HandGuidedEnvironment>(std::move(environment), path, hand.start_s, kPathPeriod, grip);
}

}  // namespace freewrist
