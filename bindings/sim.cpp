#include "common.hpp"

#include <memory>

#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/fault_injection.hpp"
#include "freewrist/sim/hand_guide.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {
namespace bindings {

void bind_sim(py::module_& m) {
  py::enum_<EnvironmentStatus>(m, "EnvironmentStatus", "Outcome of an environment (tissue) evaluation.")
      .value("OK", EnvironmentStatus::kOk)
      .value("NOT_CONVERGED", EnvironmentStatus::kNotConverged)
      .value("INVALID_INPUT", EnvironmentStatus::kInvalidInput);

  py::class_<WristEnvironment, std::shared_ptr<WristEnvironment>>(
      m, "WristEnvironment", "What surrounds the probe: decides the probe axis and the force on the robot at W.")
      .def(
          "evaluate",
          [](WristEnvironment& env, double t, const py::object& W, const py::object& axis_previous) {
            check_not_in_use(&env, "environment.evaluate");
            EnvironmentSample sample;
            const EnvironmentStatus status =
                env.evaluate(t, as_vector3(W, "W"), as_vector3(axis_previous, "axis_previous"), sample);
            return py::make_tuple(status, sample.O_probe_axis, sample.O_force_on_wrist_n);
          },
          py::arg("t"), py::arg("W"), py::arg("axis_previous"),
          "Returns (status, probe axis (3,), force on the robot at W (3,)), base frame.");
  py::class_<FreeSpaceEnvironment, WristEnvironment, std::shared_ptr<FreeSpaceEnvironment>>(
      m, "FreeSpaceEnvironment", "Free space: the clinician holds the probe orientation; no force at W.")
      .def(py::init([](const py::object& axis) {
             return std::make_shared<FreeSpaceEnvironment>(as_vector3(axis, "axis"));
           }),
           py::arg("axis"));
  py::class_<WristSpringEnvironment, WristEnvironment, std::shared_ptr<WristSpringEnvironment>>(
      m, "WristSpringEnvironment", "A linear spring pulling W to a rest point (N/m), the axis held constant.")
      .def(py::init([](const py::object& axis, const py::object& rest, const py::object& stiffness) {
             return std::make_shared<WristSpringEnvironment>(as_vector3(axis, "axis"), as_vector3(rest, "rest_point"),
                                                             as_matrix3(stiffness, "stiffness"));
           }),
           py::arg("axis"), py::arg("rest_point"), py::arg("stiffness"));

  py::class_<HandGrip>(m, "HandGrip", "The clinician's grip on the probe handle: spring (N/m), damper (N s/m), force bound (N).")
      .def(py::init<>())
      .def_readwrite("stiffness_n_m", &HandGrip::stiffness_n_m)
      .def_readwrite("damping_n_s_m", &HandGrip::damping_n_s_m)
      .def_readwrite("max_force_n", &HandGrip::max_force_n)
      .def_readwrite("release_at_end", &HandGrip::release_at_end, "Let go once the path is over.");
  py::class_<HandGuidedEnvironment, WristEnvironment, std::shared_ptr<HandGuidedEnvironment>>(m, "HandGuidedEnvironment",
                                                                                              R"doc(
The clinician's hand pulling W along a planned path (spring + damper, bounded
force), added to an inner environment (free space or a tissue model). With the
robot in FREE mode this simulates comanipulation.

HandGuidedEnvironment(inner, path (N, 3) base frame m, start s, period s, grip=HandGrip()).)doc")
      .def(py::init([](std::shared_ptr<WristEnvironment> inner, const py::object& path, double start, double period,
                       const HandGrip& grip) {
             return std::make_shared<HandGuidedEnvironment>(std::move(inner), as_rows3(path, "path"), start, period,
                                                            grip);
           }),
           py::arg("inner"), py::arg("path"), py::arg("start"), py::arg("period"), py::arg("grip") = HandGrip())
      .def("hand_target", &HandGuidedEnvironment::hand_target, py::arg("t"))
      .def_property_readonly("last_hand_force", &HandGuidedEnvironment::last_hand_force, py::return_value_policy::copy)
      .def_property_readonly("path_end", &HandGuidedEnvironment::path_end_s)
      .def_property_readonly("inner", &HandGuidedEnvironment::inner);

  py::enum_<InjectedFaultType>(m, "InjectedFaultType", "Faults SimBackend can inject, scripted in time.")
      .value("ENCODER_DROPOUT", InjectedFaultType::kEncoderDropout)
      .value("ENCODER_STUCK", InjectedFaultType::kEncoderStuck)
      .value("ENCODER_JUMP", InjectedFaultType::kEncoderJump)
      .value("ENCODER_NOISE_BURST", InjectedFaultType::kEncoderNoiseBurst)
      .value("READ_ERROR", InjectedFaultType::kReadError)
      .value("WRITE_ERROR", InjectedFaultType::kWriteError)
      .value("TORQUE_DERATING", InjectedFaultType::kTorqueDerating)
      .value("BRAKE_FAILURE", InjectedFaultType::kBrakeFailure);

  py::class_<SimBackendConfig> config(m, "SimBackendConfig", R"doc(
The simulated plant: its own ApolloModel (which may differ from the
controller's), integration step, friction, brakes, encoders.)doc");
  config.def(py::init<>())
      .def("validate", &SimBackendConfig::validate)
      .def_readwrite("plant_model", &SimBackendConfig::plant_model)
      .def_readwrite("physics_step_s", &SimBackendConfig::physics_step_s)
      .def_readwrite("max_read_interval_s", &SimBackendConfig::max_read_interval_s,
                     "Longest interval one read() integrates (s); a read further ahead fails.")
      .def_readwrite("joint_stop_stiffness_nm_rad", &SimBackendConfig::joint_stop_stiffness_nm_rad,
                     "Stiffness of the motorised joints' mechanical stops (at the plant model's joint limits).")
      .def_readwrite("joint_stop_damping_nm_s_rad", &SimBackendConfig::joint_stop_damping_nm_s_rad)
      .def_readwrite("quantize_encoders", &SimBackendConfig::quantize_encoders)
      .def_readwrite("encoder_noise_std_counts", &SimBackendConfig::encoder_noise_std_counts)
      .def_readwrite("noise_seed", &SimBackendConfig::noise_seed);
  vector3_property(config, "viscous_friction_nm_s_rad", &SimBackendConfig::viscous_friction_nm_s_rad,
                   "Per joint, N m s/rad.");
  vector3_property(config, "coulomb_friction_nm", &SimBackendConfig::coulomb_friction_nm, "Per joint, N m.");
  vector3_property(config, "brake_holding_torque_nm", &SimBackendConfig::brake_holding_torque_nm, "Per joint, N m.");
  config.def_property(
      "initial_joints_rad", [](const SimBackendConfig& c) { return Vector6d(c.initial_joints_rad); },
      [](SimBackendConfig& c, const py::object& v) { c.initial_joints_rad = as_vector6(v, "initial_joints_rad"); },
      "q1..q6 at the start, rad.");

  py::class_<SimBackend, JointBackend>(m, "SimBackend", "The simulated Apollo behind the JointBackend interface.")
      .def(py::init([](const SimBackendConfig& config, std::shared_ptr<WristEnvironment> environment) {
             check_not_in_use(environment.get(), "SimBackend.environment");
             return std::make_unique<SimBackend>(config, std::move(environment));
           }),
           py::arg("config") = SimBackendConfig(), py::arg("environment") = nullptr)
      .def_property(
          "external_wrist_force", [](const SimBackend& b) { return b.external_wrist_force(); },
          [](SimBackend& b, const py::object& f) {
            const Eigen::Vector3d force = as_vector3(f, "external_wrist_force");
            if (!force.allFinite()) throw py::value_error("external_wrist_force: must be finite");
            b.set_external_wrist_force(force);
          },
          "Force on the robot at W (base frame, N), added to the environment's.")
      .def(
          "set_environment",
          [](SimBackend& b, std::shared_ptr<WristEnvironment> environment) {
            check_not_in_use(environment.get(), "SimBackend.set_environment");
            b.set_environment(std::move(environment));
          },
          py::arg("environment"))
      .def(
          "inject",
          [](SimBackend& b, InjectedFaultType type, int joint, double t_start, double t_end, double magnitude) {
            b.inject(InjectedFault{type, joint, t_start, t_end, magnitude});
          },
          py::arg("type"), py::arg("joint") = -1, py::arg("t_start") = 0.0, py::arg("t_end") = 1e300,
          py::arg("magnitude") = 0.0,
          R"doc(Inject a fault, active for t_start <= t < t_end (simulated seconds).

joint: 0-2 motors, 3-5 wrist encoders, -1 all. magnitude: the jump (rad), the
noise std (rad) or the derated torque (N m). At most 16 faults.)doc")
      .def("clear_injected_faults", &SimBackend::clear_injected_faults)
      .def(
          "reset", [](SimBackend& b, const py::object& q) { b.reset(as_vector6(q, "joints")); }, py::arg("joints"))
      // State accessors return copies (a snapshot), never views that change as the simulation runs.
      .def_property_readonly("true_q_active", &SimBackend::true_q_active, py::return_value_policy::copy)
      .def_property_readonly("true_qd_active", &SimBackend::true_qd_active, py::return_value_policy::copy)
      .def_property_readonly("true_q_passive", &SimBackend::true_q_passive, py::return_value_policy::copy)
      .def_property_readonly("true_wrist_position", &SimBackend::true_wrist_position)
      .def_property_readonly("true_tip_position", &SimBackend::true_tip_position)
      .def_property_readonly("applied_torque", &SimBackend::applied_torque, py::return_value_policy::copy)
      .def_property_readonly("brakes_engaged", &SimBackend::brakes_engaged)
      .def_property_readonly("sim_time", &SimBackend::sim_time)
      .def_property_readonly("environment_failures", &SimBackend::environment_failures)
      .def_property_readonly("last_environment_status", &SimBackend::last_environment_status)
      .def_property_readonly("wrist_limit_hits", &SimBackend::wrist_limit_hits)
      .def_property_readonly("joint_stop_hits", &SimBackend::joint_stop_hits,
                             "Integration steps with a motorised joint past its mechanical stop.");
}

}  // namespace bindings
}  // namespace freewrist
