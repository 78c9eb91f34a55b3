// The CiA 402 CANopen backend, its configuration file, the SocketCAN
// transport and the simulated drive rig, with a batch session that runs
// Supervisor -> Cia402Backend -> CAN frames -> simulated drives -> physics in C++.
#include "common.hpp"

#include <pybind11/stl.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "freewrist/hal/cia402/cia402_backend.hpp"
#include "freewrist/hal/cia402/cia402_config.hpp"
#include "freewrist/sim/cia402_session.hpp"
#include "freewrist/sim/cia402_drive_rig.hpp"
#include "freewrist/hal/cia402/eds.hpp"
#include "freewrist/hal/cia402/socketcan_transport.hpp"

namespace freewrist {
namespace bindings {
namespace {

SimulatedCia402Drive& drive_of(SimulatedDriveRig& rig, int joint) {
  if (joint < 0 || joint > 2) throw py::index_error("joint: must be 0, 1 or 2 (joints 1 to 3)");
  return rig.drive(joint);
}

SimulatedCanopenNode& node_of(SimulatedDriveRig& rig, int node_id) {
  SimulatedCanopenNode* node = rig.node(node_id);
  if (node == nullptr) throw py::value_error("node_id: no simulated node " + std::to_string(node_id));
  return *node;
}

/// A transport whose frames cross to Python: send() calls a Python callable
/// (id, data: bytes), and Python pushes what it receives with push(). For
/// the witness tests (python-can's virtual bus, the canopen library) and any
/// Python-side CAN interface; configuration-time speed, not real time.
class PythonBridgeTransport final : public CanTransport {
 public:
  explicit PythonBridgeTransport(py::function send) : send_(std::move(send)) {}
  ~PythonBridgeTransport() override {
    py::gil_scoped_acquire gil;
    send_ = py::function();
  }
  CanStatus send(const CanFrame& f) noexcept override {
    try {
      py::gil_scoped_acquire gil;
      send_(f.id, py::bytes(reinterpret_cast<const char*>(f.data), f.dlc > 8 ? 8 : f.dlc));
      return CanStatus::kOk;
    } catch (...) {
      return CanStatus::kError;
    }
  }
  CanStatus receive(CanFrame& f) noexcept override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (queue_.empty()) return CanStatus::kEmpty;
    f = queue_.front();
    queue_.pop_front();
    return CanStatus::kOk;
  }
  CanStatus wait_readable(double timeout_s) noexcept override {
    py::gil_scoped_release release;  // the thread that answers needs the GIL
    std::unique_lock<std::mutex> lock(mutex_);
    const bool ready = cv_.wait_for(lock, std::chrono::duration<double>(timeout_s > 0.0 ? timeout_s : 0.0),
                                    [&] { return !queue_.empty(); });
    return ready ? CanStatus::kOk : CanStatus::kEmpty;
  }
  const char* name() const noexcept override { return "python bridge"; }
  void push(std::uint32_t id, const py::bytes& data) {
    const std::string bytes = data;
    if (bytes.size() > 8) throw py::value_error("data: a classic CAN frame carries at most 8 bytes");
    if (id > 0x7FF) throw py::value_error("id: an 11-bit identifier (CANopen)");
    CanFrame f;
    f.id = id;
    f.dlc = static_cast<std::uint8_t>(bytes.size());
    std::memcpy(f.data, bytes.data(), bytes.size());
    {
      std::lock_guard<std::mutex> lock(mutex_);
      queue_.push_back(f);
    }
    cv_.notify_all();
  }
  std::size_t pending() {
    std::lock_guard<std::mutex> lock(mutex_);
    return queue_.size();
  }

 private:
  py::function send_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<CanFrame> queue_;
};

py::dict load_dict(const Cia402BusLoad& load) {
  py::dict d;
  d["bits_per_period"] = load.bits_per_period;
  d["worst_bits_per_period"] = load.worst_bits_per_period;
  d["mean_bits_per_period"] = load.mean_bits_per_period;
  d["mean_worst_bits_per_period"] = load.mean_worst_bits_per_period;
  d["worst_bits_all_heartbeats_per_period"] = load.worst_bits_all_heartbeats_per_period;
  d["worst_bits_with_events_per_period"] = load.worst_bits_with_events_per_period;
  d["capacity_bits_per_period"] = load.capacity_bits_per_period;
  d["nominal"] = load.nominal();
  d["worst_case"] = load.worst_case();
  return d;
}

py::dict statistics_dict(const InProcessCanBus& bus) {
  const InProcessCanBus::Statistics& s = bus.statistics();
  py::dict d;
  d["periods"] = s.periods;
  d["mean_bits"] = s.mean_bits;
  d["max_bits"] = s.max_bits;
  d["mean_worst_bits"] = s.mean_worst_bits;
  d["max_worst_bits"] = s.max_worst_bits;
  d["late_frames"] = s.late_frames;
  d["late_cyclic_frames"] = s.late_cyclic_frames;
  d["dropped_frames"] = s.dropped_frames;
  d["error_frames"] = s.error_frames;
  d["capacity_bits_per_period"] = bus.capacity_bits_per_period();
  return d;
}

py::dict fault_dict(const Cia402Fault& f) {
  py::dict d;
  d["kind"] = f.kind;
  d["node_id"] = f.node_id;
  d["joint"] = f.joint;
  d["emcy_code"] = f.emcy_code;
  d["error_register"] = f.error_register;
  d["statusword"] = f.statusword;
  d["sdo_abort_code"] = f.sdo_abort_code;
  return d;
}

}  // namespace

void bind_cia402(py::module_& m) {
  py::enum_<WristEncoderSource>(m, "WristEncoderSource", "Where a passive wrist joint's encoder is read.")
      .value("DRIVE_AUX", WristEncoderSource::kDriveAux)
      .value("CIA406", WristEncoderSource::kCia406);
  py::enum_<RigTiming>(m, "RigTiming", R"doc(
When the simulated drives sample: END_OF_PERIOD (the state at the next tick,
as SimBackend) or AT_SYNC (the state at the SYNC: one period of measurement delay).)doc")
      .value("END_OF_PERIOD", RigTiming::kEndOfPeriod)
      .value("AT_SYNC", RigTiming::kAtSync);
  py::enum_<Cia402FaultKind>(m, "Cia402FaultKind", "Why the CiA 402 backend went to ERROR.")
      .value("NONE", Cia402FaultKind::kNone)
      .value("DRIVE_FAULT", Cia402FaultKind::kDriveFault)
      .value("EMERGENCY", Cia402FaultKind::kEmergency)
      .value("HEARTBEAT_LOST", Cia402FaultKind::kHeartbeatLost)
      .value("NODE_STATE", Cia402FaultKind::kNodeState)
      .value("STALE_PDO", Cia402FaultKind::kStalePdo)
      .value("BUS_OFF", Cia402FaultKind::kBusOff)
      .value("TRANSPORT", Cia402FaultKind::kTransport)
      .value("SDO", Cia402FaultKind::kSdo)
      .value("STATE_MACHINE", Cia402FaultKind::kStateMachine)
      .value("BAD_PDO", Cia402FaultKind::kBadPdo)
      .value("BAD_COMMAND", Cia402FaultKind::kBadCommand)
      .value("BOOT", Cia402FaultKind::kBoot);
  py::enum_<canopen::DriveState>(m, "DriveState", "The CiA 402 drive state machine.")
      .value("NOT_READY_TO_SWITCH_ON", canopen::DriveState::kNotReadyToSwitchOn)
      .value("SWITCH_ON_DISABLED", canopen::DriveState::kSwitchOnDisabled)
      .value("READY_TO_SWITCH_ON", canopen::DriveState::kReadyToSwitchOn)
      .value("SWITCHED_ON", canopen::DriveState::kSwitchedOn)
      .value("OPERATION_ENABLED", canopen::DriveState::kOperationEnabled)
      .value("QUICK_STOP_ACTIVE", canopen::DriveState::kQuickStopActive)
      .value("FAULT_REACTION_ACTIVE", canopen::DriveState::kFaultReactionActive)
      .value("FAULT", canopen::DriveState::kFault)
      .value("UNKNOWN", canopen::DriveState::kUnknown);

  py::class_<Cia402DriveConfig>(m, "Cia402DriveConfig", "One CiA 402 drive (a [jointN] section, N = 1..3).")
      .def(py::init<>())
      .def_readwrite("node_id", &Cia402DriveConfig::node_id)
      .def_readwrite("gear_ratio", &Cia402DriveConfig::gear_ratio)
      .def_readwrite("encoder_counts_per_motor_rev", &Cia402DriveConfig::encoder_counts_per_motor_rev)
      .def_readwrite("rated_torque_mnm", &Cia402DriveConfig::rated_torque_mnm)
      .def_readwrite("max_torque_permille", &Cia402DriveConfig::max_torque_permille)
      .def_readwrite("direction", &Cia402DriveConfig::direction)
      .def_readwrite("position_offset_counts", &Cia402DriveConfig::position_offset_counts)
      .def_property(
          "bus", [](const Cia402DriveConfig& d) { return d.bus + 1; },
          [](Cia402DriveConfig& d, int bus) {
            if (bus != 1 && bus != 2) throw ConfigError("bus: must be 1 (interface) or 2 (second_interface)");
            d.bus = bus - 1;
          },
          "1: [bus] interface, 2: [bus] second_interface (as in the file)")
      .def_property_readonly("eds_source",
                             [](const Cia402DriveConfig& d) { return d.eds ? d.eds->source() : std::string(); })
      .def_property_readonly("rad_per_count", &Cia402DriveConfig::rad_per_count)
      .def_property_readonly("joint_nm_per_permille", &Cia402DriveConfig::joint_nm_per_permille);
  py::class_<Cia402WristEncoderConfig>(m, "Cia402WristEncoderConfig", "One wrist encoder (a [jointN] section, N = 4..6).")
      .def(py::init<>())
      .def_readwrite("source", &Cia402WristEncoderConfig::source)
      .def_readwrite("drive", &Cia402WristEncoderConfig::drive, "index of the drive (0 = joint1) for DRIVE_AUX")
      .def_readwrite("node_id", &Cia402WristEncoderConfig::node_id, "node id for CIA406")
      .def_readwrite("counts_per_rev", &Cia402WristEncoderConfig::counts_per_rev)
      .def_readwrite("direction", &Cia402WristEncoderConfig::direction)
      .def_readwrite("offset_counts", &Cia402WristEncoderConfig::offset_counts)
      .def_property(
          "bus", [](const Cia402WristEncoderConfig& w) { return w.bus + 1; },
          [](Cia402WristEncoderConfig& w, int bus) {
            if (bus != 1 && bus != 2) throw ConfigError("bus: must be 1 (interface) or 2 (second_interface)");
            w.bus = bus - 1;
          },
          "CIA406: 1 or 2, as a drive's");
  py::class_<Cia402PdoPlan>(m, "Cia402PdoPlan", "Which frames travel in a SYNC period (the [pdo] section).")
      .def(py::init<>())
      .def_readwrite("velocity_actual", &Cia402PdoPlan::velocity_actual)
      .def_readwrite("wrist_every_n_syncs", &Cia402PdoPlan::wrist_every_n_syncs)
      .def_readwrite("cyclic_controlword", &Cia402PdoPlan::cyclic_controlword);

  py::class_<Cia402Config>(m, "Cia402Config", R"doc(
The CANopen configuration of a robot (config/apollo_cia402.ini for Apollo):
bus, node ids, gears, encoders, rated torques, directions, SYNC, heartbeats,
timeouts. Cia402Config() is the Apollo default; load_cia402_config(path)
reads a file. drives and wrist are copied out and in as lists.)doc")
      .def(py::init([] { return Cia402Config::apollo(); }))
      .def_static("apollo", &Cia402Config::apollo)
      .def_readwrite("source", &Cia402Config::source)
      .def_readwrite("robot", &Cia402Config::robot)
      .def_readwrite("interface", &Cia402Config::interface)
      .def_readwrite("bitrate", &Cia402Config::bitrate)
      .def_readwrite("sync_period_us", &Cia402Config::sync_period_us)
      .def_readwrite("master_node_id", &Cia402Config::master_node_id)
      .def_readwrite("second_interface", &Cia402Config::second_interface)
      .def_readwrite("sync_window_us", &Cia402Config::sync_window_us)
      .def_readwrite("max_worst_case_load", &Cia402Config::max_worst_case_load)
      .def_readwrite("pdo", &Cia402Config::pdo)
      .def_readwrite("producer_ms", &Cia402Config::producer_ms)
      .def_readwrite("consumer_timeout_ms", &Cia402Config::consumer_timeout_ms)
      .def_readwrite("master_producer_ms", &Cia402Config::master_producer_ms)
      .def_readwrite("drive_consumer_timeout_ms", &Cia402Config::drive_consumer_timeout_ms)
      .def_readwrite("max_pdo_age_syncs", &Cia402Config::max_pdo_age_syncs)
      .def_readwrite("sdo_timeout_ms", &Cia402Config::sdo_timeout_ms)
      .def_readwrite("boot_timeout_ms", &Cia402Config::boot_timeout_ms)
      .def_readwrite("transition_timeout_ms", &Cia402Config::transition_timeout_ms)
      .def_property(
          "drives",
          [](const Cia402Config& c) { return std::vector<Cia402DriveConfig>(c.drives.begin(), c.drives.end()); },
          [](Cia402Config& c, const std::vector<Cia402DriveConfig>& v) {
            if (v.size() != c.drives.size()) throw py::value_error("drives: expected 3 entries");
            for (std::size_t i = 0; i < v.size(); ++i) c.drives[i] = v[i];
          })
      .def_property(
          "wrist",
          [](const Cia402Config& c) { return std::vector<Cia402WristEncoderConfig>(c.wrist.begin(), c.wrist.end()); },
          [](Cia402Config& c, const std::vector<Cia402WristEncoderConfig>& v) {
            if (v.size() != c.wrist.size()) throw py::value_error("wrist: expected 3 entries");
            for (std::size_t i = 0; i < v.size(); ++i) c.wrist[i] = v[i];
          })
      .def_property_readonly("sync_period_s", &Cia402Config::sync_period_s)
      .def("wrist_phase", &Cia402Config::wrist_phase, py::arg("wrist"),
           "The staggering phase (0 .. n-1) of wrist joint (0..2)'s TPDO; its SYNC start value is phase + 1.")
      .def("sync_counter_overflow", &Cia402Config::sync_counter_overflow,
           "0x1019: 0 (SYNC without counter) unless the wrist TPDOs are staggered, then wrist_every_n_syncs.")
      .def("validate", &Cia402Config::validate, "Raise ConfigError naming file, line, field and reason.")
      .def("validate_against", &Cia402Config::validate_against, py::arg("model"))
      .def("bus_load", [](const Cia402Config& c) { return load_dict(c.bus_load()); },
           "The busiest bus: bits of its worst SYNC period (nominal, worst-case bit stuffing), its mean, and the fractions.")
      .def(
          "bus_plan",
          [](const Cia402Config& c) {
            const Cia402BusPlan plan = c.bus_plan();
            py::dict d;
            py::list frames, buses;
            for (const Cia402PlannedFrame& f : plan.frames) {
              py::dict e;
              e["name"] = f.name;
              e["cob_id"] = f.cob_id;
              e["bus"] = f.bus + 1;
              e["data_bytes"] = f.data_bytes;
              e["cyclic"] = f.cyclic;
              e["on_change"] = f.on_change;
              e["every_n_syncs"] = f.every_n_syncs;
              e["phase"] = f.phase;
              e["per_period"] = f.per_period;
              e["nominal_bits"] = f.nominal_bits();
              e["worst_case_bits"] = f.worst_case_bits();
              frames.append(e);
            }
            for (std::size_t b = 0; b < plan.buses.size(); ++b) {
              py::dict e = load_dict(plan.buses[b]);
              e["interface"] = plan.interfaces[b];
              buses.append(e);
            }
            d["frames"] = frames;
            d["buses"] = buses;
            d["max_worst_case_load"] = plan.max_worst_case_load;
            d["table"] = plan.table();
            return d;
          },
          "Every frame of a SYNC period with its bits, the load of each bus, and the printed table.");
  m.def("load_cia402_config", &load_cia402_config, py::arg("path"),
        "Read and validate a CiA 402 configuration file (ConfigError names file, line, field, reason).");
  m.def("parse_cia402_config", &parse_cia402_config, py::arg("text"), py::arg("source") = "<string>",
        py::arg("base_dir") = ".", "Parse INI text; eds = paths are relative to base_dir.");
  m.def("emcy_description", &canopen::emcy_description, py::arg("error_code"), "Meaning of a CANopen EMCY error code.");
  m.def("sdo_abort_description", &canopen::sdo_abort_description, py::arg("abort_code"));

  py::class_<CanTransport>(m, "CanTransport", "A CAN transport (SocketCAN, or the in-process bus of a rig).");
  py::class_<SocketCanTransport, CanTransport>(m, "SocketCanTransport", R"doc(
Linux SocketCAN (CAN_RAW) on an interface, e.g. SocketCanTransport("can0").
Raises ConfigError when the interface does not exist or is not CAN.)doc")
      .def(py::init<const std::string&>(), py::arg("interface"))
      .def_property_readonly("bus_off", &SocketCanTransport::bus_off)
      .def("clear_bus_off", &SocketCanTransport::clear_bus_off);

  py::class_<PythonBridgeTransport, CanTransport>(m, "PythonBridgeTransport", R"doc(
A CAN transport whose frames cross to Python: PythonBridgeTransport(send)
calls send(id, data) for every frame the backend sends; push(id, data) hands
it a received frame (thread-safe: call it from python-can's notifier).
wait_readable releases the GIL, so a Python thread can answer meanwhile.)doc")
      .def(py::init<py::function>(), py::arg("send"))
      .def("push", &PythonBridgeTransport::push, py::arg("id"), py::arg("data"))
      .def_property_readonly("pending", &PythonBridgeTransport::pending);

  py::class_<Cia402Backend, JointBackend>(m, "Cia402Backend", R"doc(
The CiA 402 drives of the motorised joints (and the wrist encoders) behind
the JointBackend interface. Cia402Backend(config, transport, second=None):
the transports are kept alive with the backend (second: [bus] second_interface's). error_message and fault tell why it is in ERROR.)doc")
      .def(py::init<const Cia402Config&, CanTransport&, CanTransport*>(), py::arg("config"), py::arg("transport"),
           py::arg("second") = nullptr, py::keep_alive<1, 3>(), py::keep_alive<1, 4>())
      .def_property_readonly("config", &Cia402Backend::config)
      .def_property_readonly("error_message", &Cia402Backend::error_message)
      .def_property_readonly("fault", [](const Cia402Backend& b) { return fault_dict(b.fault()); })
      .def("drive_state", &Cia402Backend::drive_state, py::arg("joint"), "CiA 402 state of drive joint (0..2).")
      .def("statusword", &Cia402Backend::statusword, py::arg("joint"))
      .def_property_readonly("syncs_sent", &Cia402Backend::syncs_sent)
      .def_property_readonly("frames_received", &Cia402Backend::frames_received)
      .def_property_readonly("emergencies", &Cia402Backend::emergencies)
      .def_property_readonly("late_tpdos", &Cia402Backend::late_tpdos)
      .def("sample_age_syncs", &Cia402Backend::sample_age_syncs, py::arg("joint"),
           "At the last read, SYNC periods since joint (1..6)'s sample was taken (-1: none yet).")
      .def(
          "read_drive_object",
          [](Cia402Backend& b, int drive, int index, int sub) {
            std::string bytes;
            if (!b.read_drive_object(drive, static_cast<std::uint16_t>(index), static_cast<std::uint8_t>(sub), bytes))
              throw std::runtime_error(b.error_message());
            return py::bytes(bytes);
          },
          py::arg("drive"), py::arg("index"), py::arg("subindex") = 0,
          "Configuration time: an object of drive (0..2) read by SDO (segmented when the server says so).");

  py::class_<SimulatedDriveRig>(m, "SimulatedDriveRig", R"doc(
Simulated CiA 402 drives (and CiA 406 encoders) on an in-process bus around
the simulated arm physics (a SimBackend), with fault injection.)doc")
      .def_property_readonly("physics", py::overload_cast<>(&SimulatedDriveRig::physics),
                             py::return_value_policy::reference_internal)
      .def_property_readonly("syncs", &SimulatedDriveRig::syncs)
      .def_property_readonly("time", &SimulatedDriveRig::time_s)
      .def_property_readonly("applied_torque", &SimulatedDriveRig::applied_torque, py::return_value_policy::copy)
      .def_property_readonly("all_brakes_engaged", &SimulatedDriveRig::all_brakes_engaged)
      .def_property_readonly("timing", &SimulatedDriveRig::timing)
      .def("drive_state", [](SimulatedDriveRig& r, int joint) { return drive_of(r, joint).state(); }, py::arg("joint"))
      .def("drive_output_permille", [](SimulatedDriveRig& r, int joint) { return drive_of(r, joint).output_permille(); },
           py::arg("joint"))
      .def("inject_drive_fault",
           [](SimulatedDriveRig& r, int joint, long long code, bool persistent, bool emergency) {
             // A CiA 402 error code is 16 bits: a larger one is refused, never truncated.
             if (code < 0 || code > 0xFFFF)
               throw py::value_error("error_code: must be a 16-bit CiA 402 error code in [0, 0xFFFF], got " +
                                     std::to_string(code));
             drive_of(r, joint).inject_fault(static_cast<std::uint16_t>(code), persistent, emergency);
           },
           py::arg("joint"), py::arg("error_code"), py::arg("persistent") = false, py::arg("emergency") = true,
           "Fault drive joint (0..2) now, with an EMCY of error_code unless emergency=False.")
      .def("clear_fault_cause", [](SimulatedDriveRig& r, int joint) { drive_of(r, joint).clear_fault_cause(); },
           py::arg("joint"))
      .def("set_enable_delay_syncs",
           [](SimulatedDriveRig& r, int joint, int syncs) { drive_of(r, joint).set_enable_delay_syncs(syncs); },
           py::arg("joint"), py::arg("syncs"))
      .def("set_bus_off", &SimulatedDriveRig::set_bus_off, py::arg("bus_off"))
      .def("drop_tpdos", [](SimulatedDriveRig& r, int node, int syncs) { node_of(r, node).drop_tpdos(syncs); },
           py::arg("node_id"), py::arg("syncs"), "The next syncs SYNCs give no TPDO (-1: until drop_tpdos(node, 0)).")
      .def("delay_tpdos", [](SimulatedDriveRig& r, int node, int syncs) { node_of(r, node).delay_tpdos(syncs); },
           py::arg("node_id"), py::arg("syncs"))
      .def_property_readonly("window_discards", &SimulatedDriveRig::window_discards)
      .def("inject_foreign_frames", &SimulatedDriveRig::inject_foreign_frames, py::arg("bus"), py::arg("frames"),
           "A foreign node answers every SYNC on bus (0 or 1) with frames 8-byte frames of id 0x101 (0: stop).")
      .def("set_heartbeat_enabled",
           [](SimulatedDriveRig& r, int node, bool enabled) { node_of(r, node).set_heartbeat_enabled(enabled); },
           py::arg("node_id"), py::arg("enabled"));

  py::class_<Cia402SimSession>(m, "Cia402SimSession", R"doc(
Supervisor -> Cia402Backend -> CAN frames -> simulated drives -> physics, run N
ticks at a time in C++; the same Trajectory as SimSession.

Cia402SimSession(config=Cia402Config(), backend_config=SimBackendConfig(),
controller_model=ApolloModel(), controller_config=ControllerConfig(),
environment=None, timing=RigTiming.END_OF_PERIOD).)doc")
      .def(py::init<const Cia402Config&, const SimBackendConfig&, const ApolloModel&, const ControllerConfig&,
                    std::shared_ptr<WristEnvironment>, RigTiming>(),
           py::arg("config") = Cia402Config::apollo(), py::arg("backend_config") = SimBackendConfig(),
           py::arg("controller_model") = ApolloModel(), py::arg("controller_config") = ControllerConfig(),
           py::arg("environment") = nullptr, py::arg("timing") = RigTiming::kEndOfPeriod)
      .def_property_readonly("backend", &Cia402SimSession::backend, py::return_value_policy::reference_internal)
      .def_property_readonly("rig", &Cia402SimSession::rig, py::return_value_policy::reference_internal)
      .def_property_readonly("supervisor", &Cia402SimSession::supervisor, py::return_value_policy::reference_internal)
      .def_property_readonly("time", &Cia402SimSession::time_s)
      .def_property_readonly("period", &Cia402SimSession::period_s)
      .def("enable", &Cia402SimSession::enable)
      .def("recover", &Cia402SimSession::recover)
      .def(
          "run",
          [](Cia402SimSession& s, long long n_ticks, const py::object& external_force) {
            if (n_ticks < 0) throw py::value_error("n_ticks: must be >= 0");
            if (external_force.is_none()) return s.run(n_ticks);
            const MatrixX3dRowMajor force = as_rows3(external_force, "external_force", true);
            return s.run(n_ticks, force);
          },
          py::arg("n_ticks"), py::arg("external_force") = py::none(),
          "Run n_ticks ticks in C++; external_force as SimSession.run. Returns a Trajectory.")
      .def("ticks_until_fault", &Cia402SimSession::ticks_until_fault, py::arg("max_ticks"),
           "Tick until FAULT (at most max_ticks): the ticks taken, or -1.")
      .def(
          "bus_statistics",
          [](Cia402SimSession& s, int bus) {
            if (bus < 0 || bus >= s.rig().bus_count()) throw py::index_error("bus: 0 or (with a second interface) 1");
            return statistics_dict(s.bus(bus));
          },
          py::arg("bus") = 0,
          "What the simulated bus measured per period since enable: mean and max bits (exact stuffing and the same "
          "frames with worst-case stuffing), late, dropped and error frames.")
      .def(
          "set_error_frames_per_period",
          [](Cia402SimSession& s, int bus, int n) {
            if (bus < 0 || bus >= s.rig().bus_count()) throw py::index_error("bus: 0 or (with a second interface) 1");
            s.bus(bus).set_error_frames_per_period(n);
          },
          py::arg("bus"), py::arg("n"), "Each of the first n frames after every SYNC on bus is hit by an error frame.");
}

}  // namespace bindings
}  // namespace freewrist
