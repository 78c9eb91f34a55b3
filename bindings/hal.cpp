#include "common.hpp"

#include "freewrist/hal/joint_backend.hpp"
#include "freewrist/hal/scripted_backend.hpp"

namespace freewrist {
namespace bindings {

void bind_hal(py::module_& m) {
  py::enum_<HalStatus>(m, "HalStatus", "Result of a backend call.")
      .value("OK", HalStatus::kOk)
      .value("NOT_READY", HalStatus::kNotReady)
      .value("ERROR", HalStatus::kError);
  py::enum_<LifecycleState>(m, "LifecycleState", "Lifecycle of a hardware backend (ros2_control-like).")
      .value("UNCONFIGURED", LifecycleState::kUnconfigured)
      .value("INACTIVE", LifecycleState::kInactive)
      .value("ACTIVE", LifecycleState::kActive)
      .value("ERROR", LifecycleState::kError);

  py::class_<JointState>(m, "JointState", "One backend sample (radians, N m).")
      .def(py::init<>())
      .def_readonly("stamp", &JointState::stamp_s)
      .def_readonly("q_active", &JointState::q_active)
      .def_readonly("qd_active", &JointState::qd_active)
      .def_readonly("tau_active", &JointState::tau_active)
      .def_readonly("q_passive", &JointState::q_passive)
      .def_readonly("brakes_engaged", &JointState::brakes_engaged)
      .def_readonly("sequence", &JointState::sequence);

  py::class_<JointBackend>(m, "JointBackend", R"doc(
The hardware interface: lifecycle configure/activate/deactivate/recover,
cycle read/write, brakes. read works when INACTIVE or ACTIVE; write only
when ACTIVE.)doc")
      .def("configure", &JointBackend::configure)
      .def("activate", &JointBackend::activate)
      .def("deactivate", &JointBackend::deactivate)
      .def("recover", &JointBackend::recover)
      .def("signal_error", &JointBackend::signal_error)
      .def_property_readonly("lifecycle_state", &JointBackend::lifecycle_state)
      .def(
          "read",
          [](JointBackend& b, double t) {
            JointState state;
            const HalStatus status = b.read(t, state);
            return py::make_tuple(status, state);
          },
          py::arg("t"), "Sample at time t: returns (HalStatus, JointState).")
      .def(
          "write",
          [](JointBackend& b, double t, const py::object& tau) {
            JointCommand command;
            command.tau_active = as_vector3(tau, "tau");
            return b.write(t, command);
          },
          py::arg("t"), py::arg("tau"), "Send motor torques (3,), N m.")
      .def("set_brakes", &JointBackend::set_brakes, py::arg("engaged"));

  py::class_<ScriptedBackend, JointBackend>(m, "ScriptedBackend", R"doc(
A backend with no hardware: read() returns the scripted state, write() records
the command; reads and writes can be made to fail. For dry runs, benchmarks
and tests.)doc")
      .def(py::init<>())
      .def(
          "script",
          [](ScriptedBackend& b, const py::object& q_active, const py::object& q_passive, const py::object& qd_active,
             const py::object& tau_active) {
            if (!q_active.is_none()) b.scripted_state.q_active = as_vector3(q_active, "q_active");
            if (!q_passive.is_none()) b.scripted_state.q_passive = as_vector3(q_passive, "q_passive");
            if (!qd_active.is_none()) b.scripted_state.qd_active = as_vector3(qd_active, "qd_active");
            if (!tau_active.is_none()) b.scripted_state.tau_active = as_vector3(tau_active, "tau_active");
          },
          py::arg("q_active") = py::none(), py::arg("q_passive") = py::none(), py::arg("qd_active") = py::none(),
          py::arg("tau_active") = py::none(),
          "Set what the next reads return (None keeps a field). NaN allowed. qd_active is what reads "
          "report only with derive_velocity = False.")
      .def_readwrite("derive_velocity", &ScriptedBackend::derive_velocity,
                     "True (default): reads report the difference of successive scripted positions as the drive "
                     "velocity, as a drive differentiates its encoder; False: the scripted qd_active.")
      .def_readwrite("fail_reads", &ScriptedBackend::fail_reads)
      .def_readwrite("fail_writes", &ScriptedBackend::fail_writes)
      .def_property_readonly("scripted_state", [](const ScriptedBackend& b) { return b.scripted_state; })
      .def_property_readonly("last_command", [](const ScriptedBackend& b) { return b.last_command().tau_active; })
      .def_property_readonly("brakes_engaged", &ScriptedBackend::brakes_engaged)
      .def_property_readonly("writes", &ScriptedBackend::writes)
      .def("heal", &ScriptedBackend::heal, "Back to the nominal state with reads and writes working.");
}

}  // namespace bindings
}  // namespace freewrist
