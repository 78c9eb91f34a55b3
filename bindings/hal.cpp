#include "common.hpp"

#include "freewrist/hal/joint_backend.hpp"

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
}

}  // namespace bindings
}  // namespace freewrist
