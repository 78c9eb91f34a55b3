#include "freewrist/sim/cia402_drive_rig.hpp"

#include <cmath>

namespace freewrist {
namespace {

SimBackendConfig drive_quantized(SimBackendConfig plant) {
  plant.quantize_encoders = false;  // the drives count
  return plant;
}

}  // namespace

SimulatedDriveRig::SimulatedDriveRig(InProcessCanBus& bus, const Cia402Config& config, const SimBackendConfig& plant,
                                     std::shared_ptr<WristEnvironment> environment, RigTiming timing)
    : bus_(bus), config_(config), timing_(timing), port_(bus.add_port(1024)), period_s_(config.sync_period_s()) {
  config_.validate();
  physics_ = std::make_unique<SimBackend>(drive_quantized(plant), std::move(environment));
  if (physics_->configure() != HalStatus::kOk || physics_->activate() != HalStatus::kOk)
    throw ConfigError("SimulatedDriveRig: the physics backend did not start");
  physics_->set_brakes(true);
  physics_->read(0.0, measured_);
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const bool aux = config_.aux_wrist_of(i) >= 0;
    drives_[static_cast<std::size_t>(i)] = std::make_unique<SimulatedCia402Drive>(
        static_cast<std::uint8_t>(config_.drives[static_cast<std::size_t>(i)].node_id), port_, aux);
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const Cia402WristEncoderConfig& w = config_.wrist[static_cast<std::size_t>(i)];
    if (w.source == WristEncoderSource::kCia406)
      encoders_[static_cast<std::size_t>(i)] = std::make_unique<SimulatedCia406Encoder>(
          static_cast<std::uint8_t>(w.node_id), port_, static_cast<std::uint32_t>(w.counts_per_rev));
  }
  sample();
  port_.set_listener(this);
}

SimulatedCanopenNode* SimulatedDriveRig::node(int node_id) noexcept {
  SimulatedCanopenNode* found = nullptr;
  each_node([&](SimulatedCanopenNode& n) {
    if (n.node_id() == node_id) found = &n;
  });
  return found;
}

bool SimulatedDriveRig::all_brakes_engaged() const noexcept {
  for (const auto& d : drives_)
    if (!d->brake_engaged()) return false;
  return true;
}

void SimulatedDriveRig::on_can_frame(const CanFrame& frame) noexcept {
  if (!frame.error() && frame.id == canopen::kSyncId && frame.dlc <= 1) {
    on_sync();
    return;
  }
  each_node([&](SimulatedCanopenNode& n) { n.receive(frame); });
  // An event-driven RPDO (the brake) acts at once.
  apply_to_physics();
}

void SimulatedDriveRig::apply_to_physics() noexcept {
  JointCommand command;
  bool brake = false;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const SimulatedCia402Drive& d = *drives_[static_cast<std::size_t>(i)];
    const Cia402DriveConfig& c = config_.drives[static_cast<std::size_t>(i)];
    command.tau_active(i) = c.direction * d.output_permille() * c.joint_nm_per_permille();
    brake = brake || d.brake_engaged();
  }
  tau_ = command.tau_active;
  const double t = time_s();
  physics_->write(t, command);
  physics_->set_brakes(brake);
}

void SimulatedDriveRig::advance() noexcept {
  ++periods_;
  physics_->read(time_s(), measured_);
}

void SimulatedDriveRig::sample() noexcept {
  for (int i = 0; i < kNumActiveJoints; ++i) {
    SimulatedCia402Drive& d = *drives_[static_cast<std::size_t>(i)];
    const Cia402DriveConfig& c = config_.drives[static_cast<std::size_t>(i)];
    const std::int64_t position = c.position_counts(measured_.q_active(i));
    const std::int64_t velocity = c.velocity_counts(physics_->true_qd_active()(i));
    const long torque = std::lround(c.direction * physics_->applied_torque()(i) / c.joint_nm_per_permille());
    const int w = config_.aux_wrist_of(i);
    const std::int64_t aux = w < 0 ? 0 : config_.wrist[static_cast<std::size_t>(w)].counts(measured_.q_passive(w));
    d.set_actual_values(static_cast<std::int32_t>(position), static_cast<std::int32_t>(velocity),
                        static_cast<std::int16_t>(torque), static_cast<std::int32_t>(aux));
  }
  for (int w = 0; w < kNumPassiveJoints; ++w) {
    SimulatedCia406Encoder* e = encoders_[static_cast<std::size_t>(w)].get();
    if (e == nullptr) continue;
    const Cia402WristEncoderConfig& wc = config_.wrist[static_cast<std::size_t>(w)];
    e->set_position(static_cast<std::uint32_t>(wc.counts(measured_.q_passive(w))));
  }
}

void SimulatedDriveRig::on_sync() noexcept {
  ++syncs_;
  synced_this_period_ = true;
  if (timing_ == RigTiming::kAtSync && started_) advance();
  each_node([](SimulatedCanopenNode& n) { n.sync_actuate(); });
  apply_to_physics();
  if (timing_ == RigTiming::kEndOfPeriod && started_) advance();
  started_ = true;
  sample();
  const double dt = period_s_;
  each_node([dt](SimulatedCanopenNode& n) { n.advance_time(dt); });
  apply_to_physics();  // a drive whose master went silent has just braked
  each_node([](SimulatedCanopenNode& n) { n.sync_transmit(); });
}

void SimulatedDriveRig::idle_period() noexcept {
  const double dt = period_s_;
  each_node([dt](SimulatedCanopenNode& n) { n.advance_time(dt); });
  apply_to_physics();
  advance();
  sample();
}

void SimulatedDriveRig::finish_period() noexcept {
  if (!synced_this_period_) idle_period();
  synced_this_period_ = false;
}

}  // namespace freewrist
