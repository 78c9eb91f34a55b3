// The simulated drive rig: the simulated Apollo physics (a SimBackend, driven
// through its public JointBackend interface) behind three simulated CiA 402
// drives and the wrist encoders (on the drives' auxiliary inputs or CiA 406
// nodes), all on an in-process CAN bus. A Cia402Backend on another port of
// the same bus sees what it would see on a real bus:
//   Supervisor -> Cia402Backend -> CAN frames -> simulated drives -> physics.
//
// Time: the rig advances the physics by one SYNC period per SYNC it
// receives (or per idle_period() when a period passes without one: bus-off,
// a backend in ERROR). On a SYNC the drives first actuate the RPDOs received
// before it (controlword, target torque), then
//   kEndOfPeriod (default): the physics runs one period under that torque and
//     the TPDOs carry the state at the end of it: what the next tick's read
//     sees is sampled at that tick, as on SimBackend (a master that sends SYNC
//     just before it reads);
//   kAtSync: the TPDOs carry the state at the SYNC itself, then the physics
//     runs: one period of measurement delay, as with a master that sends SYNC
//     after its RPDOs and reads the answers a period later.
// The first SYNC after construction samples without advancing.
// Per-joint brakes are lumped: SimBackend has one brake flag, engaged while
// any drive holds its brake.
//
// Two buses ([bus] second_interface): each node sits on its own bus; the
// period's step runs when the SYNC has reached every bus. What the nodes send
// during a step goes out per bus in identifier order (arbitration); a
// synchronous TPDO that would end later than its node's synchronous window
// (0x1007) after the SYNC is discarded by the node (EMCY 0x8100), as CiA 301
// lets a node do. When the buses count bits (Cia402SimStack sets that), the
// rig closes each bus's period in finish_period().
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "freewrist/hal/cia402/cia402_config.hpp"
#include "freewrist/hal/cia402/in_process_bus.hpp"
#include "freewrist/sim/simulated_devices.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {

enum class RigTiming : int { kEndOfPeriod = 0, kAtSync = 1 };

class SimulatedDriveRig final {
 public:
  /// Builds the devices of config (node ids, aux or CiA 406 encoders) on a new
  /// port of bus (and of second, the second interface's, when config has
  /// one), around a SimBackend of plant (its encoders are quantized by the
  /// drives, not by SimBackend). The buses must outlive the rig.
  SimulatedDriveRig(InProcessCanBus& bus, const Cia402Config& config, const SimBackendConfig& plant = SimBackendConfig{},
                    std::shared_ptr<WristEnvironment> environment = nullptr,
                    RigTiming timing = RigTiming::kEndOfPeriod, InProcessCanBus* second = nullptr);
  ~SimulatedDriveRig();

  void on_can_frame(int bus, const CanFrame& frame) noexcept;
  /// A SYNC period passed without a SYNC reaching the drives: physics and
  /// timers run on (the drives' heartbeat consumers notice a silent master).
  void idle_period() noexcept;
  /// Call once per control period: runs idle_period() if no SYNC arrived since the last call.
  void finish_period() noexcept;

  SimBackend& physics() noexcept { return *physics_; }
  const SimBackend& physics() const noexcept { return *physics_; }
  SimulatedCia402Drive& drive(int joint) { return *drives_.at(static_cast<std::size_t>(joint)); }
  /// The CiA 406 encoder of wrist joint i (0..2), or nullptr when it is on a drive.
  SimulatedCia406Encoder* encoder(int wrist) { return encoders_.at(static_cast<std::size_t>(wrist)).get(); }
  /// The device with this node id, or nullptr.
  SimulatedCanopenNode* node(int node_id) noexcept;
  InProcessCanBus& bus(int index = 0) noexcept { return index == 0 ? bus_ : *second_; }
  int bus_count() const noexcept { return second_ == nullptr ? 1 : 2; }
  const Cia402Config& config() const noexcept { return config_; }
  RigTiming timing() const noexcept { return timing_; }

  std::uint64_t syncs() const noexcept { return syncs_; }
  std::uint64_t periods() const noexcept { return periods_; }
  double time_s() const noexcept { return static_cast<double>(periods_) * period_s_; }
  /// Joint torques the drives apply (N m, joint side).
  const Eigen::Vector3d& applied_torque() const noexcept { return tau_; }
  /// True when every drive holds its brake.
  bool all_brakes_engaged() const noexcept;

  // Fault injection shortcuts (the devices have the full set).
  void inject_drive_fault(int joint, std::uint16_t error_code, bool persistent = false, bool emergency = true) noexcept {
    drives_[static_cast<std::size_t>(joint)]->inject_fault(error_code, persistent, emergency);
  }
  void set_bus_off(bool bus_off) noexcept {
    bus_.set_bus_off(bus_off);
    if (second_ != nullptr) second_->set_bus_off(bus_off);
  }
  /// A foreign node answers every SYNC on bus `bus` with `frames` 8-byte
  /// frames of identifier 0x101, which outrank every TPDO (an overload at run time).
  void inject_foreign_frames(int bus, int frames) noexcept { foreign_frames_[bus == 0 ? 0 : 1] = frames < 0 ? 0 : frames; }
  /// Synchronous TPDOs the nodes discarded for missing their window.
  std::uint64_t window_discards() const noexcept { return window_discards_; }

 private:
  class Port;      // a node's transmitter: into the step's burst, or straight to its bus
  class Listener;  // one per bus
  void on_sync() noexcept;
  void flush_burst() noexcept;
  int bus_of_node(const SimulatedCanopenNode& node) const noexcept;
  void advance() noexcept;
  void apply_to_physics() noexcept;
  void sample() noexcept;
  template <typename F>
  void each_node(F f) noexcept {
    for (auto& d : drives_) f(*d);
    for (auto& e : encoders_)
      if (e) f(*e);
  }

  InProcessCanBus& bus_;
  InProcessCanBus* second_;
  Cia402Config config_;
  RigTiming timing_;
  std::array<InProcessCanPort*, 2> ports_{};
  std::array<std::unique_ptr<Listener>, 2> listeners_;
  std::vector<std::unique_ptr<Port>> node_ports_;
  struct Burst {
    SimulatedCanopenNode* node = nullptr;  // nullptr: foreign traffic
    int bus = 0;
    CanFrame frame;
  };
  static constexpr int kBurstCapacity = 256;
  std::array<Burst, kBurstCapacity> burst_{};
  int burst_count_ = 0;
  bool collecting_ = false;
  std::array<bool, 2> synced_bus_{};
  std::uint8_t sync_counter_ = 0;
  std::array<int, 2> foreign_frames_{};
  std::uint64_t window_discards_ = 0;
  std::unique_ptr<SimBackend> physics_;
  std::array<std::unique_ptr<SimulatedCia402Drive>, kNumActiveJoints> drives_;
  std::array<std::unique_ptr<SimulatedCia406Encoder>, kNumPassiveJoints> encoders_;
  double period_s_;
  bool started_ = false;
  std::uint64_t syncs_ = 0;
  std::uint64_t periods_ = 0;
  bool synced_this_period_ = false;
  JointState measured_;
  Eigen::Vector3d tau_ = Eigen::Vector3d::Zero();
};

}  // namespace freewrist
