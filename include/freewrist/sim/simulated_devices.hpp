// Simulated CANopen devices that speak the same frames as real ones: a CiA
// 402 drive and a CiA 406 encoder, each with its NMT state machine, an
// expedited SDO server that aborts on unknown objects, PDOs mapped through
// 0x1600/0x1A00 (synchronous or event-driven), SYNC, heartbeat producer and
// consumer, EMCY, and injectable faults. SimulatedDriveRig (sim/cia402_drive_rig.hpp)
// puts them on an in-process bus around the simulated arm physics.
//
// Everything after construction is allocation-free and noexcept.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "freewrist/hal/cia402/can_transport.hpp"
#include "freewrist/hal/cia402/canopen.hpp"

namespace freewrist {

/// NMT, SDO server, PDO engine, heartbeat and EMCY; the application objects
/// (0x6000..) come from the derived device.
class SimulatedCanopenNode {
 public:
  virtual ~SimulatedCanopenNode() = default;
  SimulatedCanopenNode(const SimulatedCanopenNode&) = delete;
  SimulatedCanopenNode& operator=(const SimulatedCanopenNode&) = delete;

  std::uint8_t node_id() const noexcept { return id_; }
  canopen::NmtState nmt_state() const noexcept { return nmt_; }

  /// A frame from the bus (NMT, SDO, RPDO, the master's heartbeat).
  void receive(const CanFrame& frame) noexcept;
  /// SYNC, first phase: the synchronous RPDOs received since the last SYNC take effect.
  void sync_actuate() noexcept;
  /// SYNC, last phase: the synchronous TPDOs go out (subject to drop/delay).
  /// counter: the SYNC's counter (0: a SYNC without one); a TPDO with a SYNC
  /// start value waits for that counter before its first transmission.
  void sync_transmit(std::uint8_t counter = 0) noexcept;
  /// A synchronous TPDO of this node missed the synchronous window (0x1007)
  /// and was discarded: EMCY 0x8100 once per SYNC (CiA 301: "may be transmitted").
  void window_expired() noexcept;
  std::uint32_t sync_window_us() const noexcept { return window_us_; }
  std::uint64_t window_discards() const noexcept { return window_discards_; }
  std::uint8_t sync_counter_overflow() const noexcept { return counter_overflow_; }
  /// dt seconds passed: heartbeat producer, heartbeat consumer (the master).
  void advance_time(double dt_s) noexcept;

  // ---- fault injection ---------------------------------------------------------
  /// false: the node's heartbeat and boot-up messages stop (a lost heartbeat).
  void set_heartbeat_enabled(bool enabled) noexcept { heartbeat_enabled_ = enabled; }
  /// The next n SYNCs produce no TPDO (n < 0: until drop_tpdos(0)).
  void drop_tpdos(int syncs) noexcept { drop_remaining_ = syncs; }
  /// Each TPDO leaves n SYNC periods late (0: on time).
  void delay_tpdos(int syncs) noexcept { delay_syncs_ = syncs < 0 ? 0 : syncs; }
  /// Transmit an EMCY now.
  void send_emergency(std::uint16_t error_code, std::uint8_t error_register) noexcept;

  std::uint64_t sdo_requests() const noexcept { return sdo_requests_; }
  std::uint64_t sdo_aborts() const noexcept { return sdo_aborts_; }
  std::uint32_t last_abort_code() const noexcept { return last_abort_; }
  std::uint64_t tpdos_sent() const noexcept { return tpdos_sent_; }
  std::uint16_t producer_heartbeat_ms() const noexcept { return producer_ms_; }
  std::uint32_t consumer_heartbeat() const noexcept { return consumer_; }
  std::uint32_t sync_period_us() const noexcept { return cycle_period_us_; }
  /// The mapping entries of RPDO/TPDO p (0-based), for tests.
  int tpdo_mapping(int p, std::uint32_t* entries) const noexcept;
  int rpdo_mapping(int p, std::uint32_t* entries) const noexcept;
  /// 0x2000, the label a DCF may write (segmented when longer than 4 bytes).
  std::string label() const { return std::string(label_, static_cast<std::size_t>(label_size_)); }
  std::uint8_t tpdo_transmission(int p) const noexcept { return p >= 0 && p < kPdos ? tpdo_[static_cast<std::size_t>(p)].transmission : 0; }
  std::uint8_t tpdo_sync_start(int p) const noexcept { return p >= 0 && p < kPdos ? tpdo_[static_cast<std::size_t>(p)].sync_start : 0; }

 protected:
  enum class Lookup : int { kFound = 0, kNoObject = 1, kNoSubindex = 2 };
  struct ObjectInfo {
    std::uint8_t size = 4;  // bytes; for a string its capacity
    bool string = false;    // VISIBLE_STRING: read and written by segmented SDO as well
    bool writable = false;
    bool rx_mappable = false;  // may be in an RPDO
    bool tx_mappable = false;  // may be in a TPDO
  };

  SimulatedCanopenNode(std::uint8_t node_id, CanTransport& port, std::uint32_t device_type,
                       const char* device_name) noexcept;

  virtual Lookup app_object(std::uint16_t index, std::uint8_t subindex, ObjectInfo& info) const noexcept = 0;
  virtual std::uint32_t app_read(std::uint16_t index, std::uint8_t subindex) const noexcept = 0;
  /// 0 or an SDO abort code.
  virtual std::uint32_t app_write(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept = 0;
  virtual void on_reset_communication() noexcept {}
  /// NMT reset node: the application restarts too.
  virtual void on_reset_node() noexcept {}
  /// The node left NMT OPERATIONAL (stop, pre-operational, reset).
  virtual void on_left_operational() noexcept {}
  /// The master's heartbeat stopped for longer than 0x1016 allows.
  virtual void on_master_lost() noexcept {}
  /// After sync_actuate applied the RPDOs.
  virtual void on_sync_actuated() noexcept {}
  /// An event-driven RPDO was applied.
  virtual void on_event_rpdo() noexcept {}

  void transmit(const CanFrame& frame) noexcept;
  std::uint8_t error_register_ = 0;

 private:
  static constexpr int kPdos = 2;
  static constexpr int kMaxEntries = 8;
  static constexpr int kDelayQueue = 64;
  static constexpr int kStringBytes = 48;
  struct Pdo {
    std::uint32_t cob_id = canopen::kPdoInvalid;
    std::uint8_t transmission = canopen::kTransmissionEvent;
    std::uint8_t count = 0;
    std::uint32_t map[kMaxEntries] = {0, 0, 0, 0, 0, 0, 0, 0};
    bool latched = false;
    std::uint8_t data[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    std::uint8_t sync_counter = 0;
    std::uint8_t sync_start = 0;  // sub 6
    bool started = false;         // the start value has been seen
  };
  struct Segmented {  // one SDO segmented transfer under way
    bool active = false;
    bool download = false;
    std::uint16_t index = 0;
    std::uint8_t subindex = 0;
    std::uint8_t toggle = 0;
    int offset = 0;
    int size = 0;
    char data[kStringBytes] = {};
  };
  struct Delayed {
    CanFrame frame;
    std::uint64_t release_sync = 0;
  };

  void reset_communication() noexcept;
  void serve_sdo(const CanFrame& frame) noexcept;
  Lookup object(std::uint16_t index, std::uint8_t subindex, ObjectInfo& info) const noexcept;
  std::uint32_t read_object(std::uint16_t index, std::uint8_t subindex) const noexcept;
  std::uint32_t write_object(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept;
  std::uint32_t check_mapping(const Pdo& pdo, int count, bool rx) const noexcept;
  void apply_rpdo(const Pdo& pdo, const std::uint8_t* data) noexcept;
  void send_tpdo(Pdo& pdo) noexcept;
  void serve_segment(const CanFrame& frame) noexcept;
  /// String objects: 0x1008 device name (ro), 0x2000 a label (rw, kStringBytes).
  int read_string(std::uint16_t index, char* out) const noexcept;

  std::uint8_t id_;
  CanTransport& port_;
  std::uint32_t device_type_;
  canopen::NmtState nmt_ = canopen::NmtState::kPreOperational;
  std::array<Pdo, kPdos> rpdo_{};
  std::array<Pdo, kPdos> tpdo_{};
  std::uint32_t cob_id_sync_ = canopen::kSyncId;
  std::uint32_t cycle_period_us_ = 0;
  std::uint32_t window_us_ = 0;
  std::uint8_t counter_overflow_ = 0;
  bool window_emcy_sent_ = false;
  std::uint64_t window_discards_ = 0;
  const char* device_name_;
  char label_[kStringBytes] = {};
  int label_size_ = 0;
  Segmented segmented_;
  std::uint16_t producer_ms_ = 0;
  std::uint32_t consumer_ = 0;  // node << 16 | ms
  double heartbeat_elapsed_s_ = 0.0;
  double master_silent_s_ = 0.0;
  bool master_seen_ = false;
  bool master_lost_ = false;
  bool heartbeat_enabled_ = true;
  int drop_remaining_ = 0;
  int delay_syncs_ = 0;
  std::uint64_t syncs_ = 0;
  std::array<Delayed, kDelayQueue> delayed_{};
  int delayed_count_ = 0;
  std::uint64_t sdo_requests_ = 0;
  std::uint64_t sdo_aborts_ = 0;
  std::uint32_t last_abort_ = 0;
  std::uint64_t tpdos_sent_ = 0;
};

/// A CiA 402 servo drive in cyclic synchronous torque mode. Losing NMT
/// OPERATIONAL while the power stage is on faults it (0x6007 abort connection
/// option 1: EMCY 0x8100); an NMT reset node restarts it in SWITCH ON DISABLED,
/// brake set. A silent master (0x1016) faults it with EMCY 0x8130. The rig feeds it
/// the physics (set_actual_values) and reads its output (output_permille, brake_engaged).
class SimulatedCia402Drive final : public SimulatedCanopenNode {
 public:
  SimulatedCia402Drive(std::uint8_t node_id, CanTransport& port, bool has_aux_encoder) noexcept;
  /// The name in 0x1008 (and in its EDS, config/eds/freewrist_sim_drive.eds).
  static constexpr const char* kDeviceName = "freewrist simulated CiA 402 drive";

  canopen::DriveState state() const noexcept { return state_; }
  std::uint16_t statusword() const noexcept { return canopen::statusword_for(state_); }
  std::uint16_t controlword() const noexcept { return controlword_; }
  std::int8_t mode_of_operation() const noexcept { return mode_; }
  std::uint32_t rated_torque_mnm() const noexcept { return rated_torque_mnm_; }
  std::uint16_t max_torque_permille() const noexcept { return max_torque_permille_; }
  /// Torque the power stage applies, per mille of rated (0 unless OPERATION ENABLED).
  int output_permille() const noexcept;
  /// The holding brake: engaged unless OPERATION ENABLED and 0x60FE:01 bit 0 is clear.
  bool brake_engaged() const noexcept;
  /// The physics, in drive units: counts, counts/s, per mille; aux: auxiliary encoder counts.
  void set_actual_values(std::int32_t position, std::int32_t velocity, std::int16_t torque_permille,
                         std::int32_t aux_position) noexcept;

  // ---- fault injection ---------------------------------------------------------
  /// The drive faults now (FAULT state, power off, brake, EMCY with this code
  /// unless emergency is false: then only the statusword tells).
  /// persistent: a fault reset does not clear it until clear_fault_cause().
  void inject_fault(std::uint16_t error_code, bool persistent = false, bool emergency = true) noexcept;
  void clear_fault_cause() noexcept { fault_persistent_ = false; }
  /// SYNCs the power stage needs to come up on "enable operation" (default 0).
  void set_enable_delay_syncs(int syncs) noexcept { enable_delay_syncs_ = syncs < 0 ? 0 : syncs; }

 protected:
  Lookup app_object(std::uint16_t index, std::uint8_t subindex, ObjectInfo& info) const noexcept override;
  std::uint32_t app_read(std::uint16_t index, std::uint8_t subindex) const noexcept override;
  std::uint32_t app_write(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept override;
  void on_master_lost() noexcept override;
  void on_sync_actuated() noexcept override { step_state_machine(); }
  void on_reset_node() noexcept override;
  void on_left_operational() noexcept override;

 private:
  void step_state_machine() noexcept;
  void enter_fault(std::uint16_t error_code, std::uint8_t error_register, bool emergency = true) noexcept;

  bool has_aux_;
  canopen::DriveState state_ = canopen::DriveState::kSwitchOnDisabled;
  std::uint16_t controlword_ = 0;
  bool fault_reset_previous_ = false;
  bool fault_persistent_ = false;
  std::int8_t mode_ = 0;
  std::int16_t target_torque_ = 0;
  std::uint16_t max_torque_permille_ = 1000;
  std::uint32_t rated_torque_mnm_ = 1000;
  std::uint32_t digital_outputs_ = canopen::kDigitalOutputSetBrake;
  std::int32_t position_ = 0;
  std::int32_t velocity_ = 0;
  std::int16_t torque_actual_ = 0;
  std::int32_t aux_position_ = 0;
  int enable_delay_syncs_ = 0;
  int enable_wait_ = 0;
};

/// A CiA 406 absolute encoder: position value 0x6004 in its TPDO1.
class SimulatedCia406Encoder final : public SimulatedCanopenNode {
 public:
  SimulatedCia406Encoder(std::uint8_t node_id, CanTransport& port, std::uint32_t counts_per_rev) noexcept;
  static constexpr const char* kDeviceName = "freewrist simulated CiA 406 encoder";
  void set_position(std::uint32_t counts) noexcept { position_ = counts; }
  std::uint32_t position() const noexcept { return position_; }

 protected:
  Lookup app_object(std::uint16_t index, std::uint8_t subindex, ObjectInfo& info) const noexcept override;
  std::uint32_t app_read(std::uint16_t index, std::uint8_t subindex) const noexcept override;
  std::uint32_t app_write(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept override;

 private:
  std::uint32_t counts_per_rev_;
  std::uint32_t position_ = 0;
};

}  // namespace freewrist
