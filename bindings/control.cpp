#include "common.hpp"

#include "freewrist/control/supervisor.hpp"

namespace freewrist {
namespace bindings {
namespace {

template <class T>
void vector3_property(py::class_<T>& cls, const char* name, Eigen::Vector3d T::*member, const char* doc) {
  cls.def_property(
      name, [member](const T& self) { return Eigen::Vector3d(self.*member); },
      [member, name](T& self, const py::object& value) { self.*member = as_vector3(value, name); }, doc);
}

}  // namespace

void bind_control(py::module_& m) {
  py::enum_<Mode>(m, "Mode", "Operating mode of the supervisor.")
      .value("DISABLED", Mode::kDisabled)
      .value("FREE", Mode::kFree)
      .value("LOCKED", Mode::kLocked)
      .value("ADJUSTMENT", Mode::kAdjustment)
      .value("FAULT", Mode::kFault);
  py::enum_<FaultCause>(m, "FaultCause", "Why the supervisor latched FAULT.")
      .value("NONE", FaultCause::kNone)
      .value("BACKEND_READ_ERROR", FaultCause::kBackendReadError)
      .value("BACKEND_WRITE_ERROR", FaultCause::kBackendWriteError)
      .value("NON_FINITE_STATE", FaultCause::kNonFiniteState)
      .value("NON_FINITE_COMMAND", FaultCause::kNonFiniteCommand)
      .value("CLOCK_NOT_MONOTONIC", FaultCause::kClockNotMonotonic);
  py::enum_<CommandStatus>(m, "CommandStatus", "Answer of the supervisor to a command.")
      .value("ACCEPTED", CommandStatus::kAccepted)
      .value("REJECTED_IN_FAULT", CommandStatus::kRejectedInFault)
      .value("REJECTED_DISABLED", CommandStatus::kRejectedDisabled)
      .value("REJECTED_INVALID", CommandStatus::kRejectedInvalid)
      .value("BACKEND_ERROR", CommandStatus::kBackendError);
  py::enum_<TickStatus>(m, "TickStatus", "Outcome of one control tick.")
      .value("OK", TickStatus::kOk)
      .value("LIMITED", TickStatus::kLimited)
      .value("DISABLED", TickStatus::kDisabled)
      .value("FAULT", TickStatus::kFault);

  py::class_<WristImpedanceGains>(m, "WristImpedanceGains",
                                  "Impedance at W: f = k_p e + k_i int(e) - k_d v_W (N/m, N/(m s), N s/m).")
      .def(py::init<>())
      .def_readwrite("stiffness", &WristImpedanceGains::stiffness_n_m)
      .def_readwrite("integral_gain", &WristImpedanceGains::integral_gain_n_m_s)
      .def_readwrite("damping", &WristImpedanceGains::damping_n_s_m)
      .def_readwrite("integral_force_limit", &WristImpedanceGains::integral_force_limit_n);
  py::class_<SetpointLimits>(m, "SetpointLimits", "Speed (m/s) and acceleration (m/s^2) bounds of W's set-point.")
      .def(py::init<>())
      .def_readwrite("max_speed", &SetpointLimits::max_speed_m_s)
      .def_readwrite("max_acceleration", &SetpointLimits::max_acceleration_m_s2);
  py::class_<ControllerConfig> config(m, "ControllerConfig", "Gains and limits of the 1 kHz torque loop.");
  config.def(py::init<>())
      .def("validate", &ControllerConfig::validate)
      .def_readwrite("period", &ControllerConfig::period_s)
      .def_readwrite("impedance", &ControllerConfig::impedance)
      .def_readwrite("free_damping", &ControllerConfig::free_damping_n_s_m)
      .def_readwrite("velocity_filter_cutoff_hz", &ControllerConfig::velocity_filter_cutoff_hz)
      .def_readwrite("torque_limit_scale", &ControllerConfig::torque_limit_scale)
      .def_readwrite("adjustment", &ControllerConfig::adjustment);
  vector3_property(config, "torque_rate_limit", &ControllerConfig::torque_rate_limit_nm_s,
                   "Per-joint torque rate limit, N m/s.");

  py::class_<TickRecord>(m, "TickRecord", "What one tick saw and did (base frame).")
      .def_readonly("t", &TickRecord::t_s)
      .def_readonly("mode", &TickRecord::mode)
      .def_readonly("fault", &TickRecord::fault)
      .def_readonly("status", &TickRecord::status)
      .def_readonly("q_active", &TickRecord::q_active)
      .def_readonly("qd_filtered", &TickRecord::qd_filtered)
      .def_readonly("q_passive", &TickRecord::q_passive)
      .def_readonly("O_W", &TickRecord::O_W)
      .def_readonly("O_T", &TickRecord::O_T)
      .def_readonly("O_W_setpoint", &TickRecord::O_W_setpoint)
      .def_readonly("O_force_at_W", &TickRecord::O_force_at_W)
      .def_readonly("tau_requested", &TickRecord::tau_requested)
      .def_readonly("tau_command", &TickRecord::tau_command);

  py::class_<Supervisor>(m, "Supervisor", R"doc(
Mode logic and the 1 kHz tick: read -> kinematics -> law -> safety filter -> write.
Modes DISABLED, FREE, LOCKED, ADJUSTMENT, FAULT; faults latch until recover().)doc")
      .def(py::init<JointBackend&, const ApolloModel&, const ControllerConfig&>(), py::arg("backend"),
           py::arg("model") = ApolloModel(), py::arg("config") = ControllerConfig(), py::keep_alive<1, 2>())
      .def("enable", &Supervisor::enable, py::arg("t"))
      .def("disable", &Supervisor::disable)
      .def("request_mode", &Supervisor::request_mode, py::arg("mode"))
      .def(
          "set_wrist_goal",
          [](Supervisor& s, const py::object& goal) {
            const DoubleArray a = as_double_array(goal, "goal");
            if (a.ndim() != 1 || a.shape(0) != 3)
              throw py::value_error("goal: expected shape (3,), got " + shape_string(a));
            return s.set_wrist_goal(Eigen::Vector3d(a.at(0), a.at(1), a.at(2)));
          },
          py::arg("goal"), "Goal of W in ADJUSTMENT (base frame, m). A non-finite goal is REJECTED_INVALID.")
      .def("recover", &Supervisor::recover, py::arg("t"))
      .def("tick", &Supervisor::tick, py::arg("t"))
      .def_property_readonly("mode", &Supervisor::mode)
      .def_property_readonly("fault_cause", &Supervisor::fault_cause)
      .def_property_readonly("last_tick", &Supervisor::last_tick, py::return_value_policy::copy)
      .def_property_readonly("config", &Supervisor::config, py::return_value_policy::copy)
      .def_property_readonly("integral", [](const Supervisor& s) { return s.impedance().integral(); })
      .def_property_readonly("tick_count", &Supervisor::tick_count);
}

}  // namespace bindings
}  // namespace freewrist
