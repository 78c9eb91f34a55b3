#include "common.hpp"

#include <cctype>
#include <string>

#include "freewrist/config_error.hpp"
#include "freewrist/control/supervisor.hpp"
#include "freewrist/estimation/estimator.hpp"

namespace freewrist {
namespace bindings {
namespace {

/// A Python enum from its C++ table of names (named_enum.hpp): each value
/// named in upper case, with its description as its doc.
template <class Enum, std::size_t N>
void bind_named_enum(py::module_& m, const char* name, const char* doc, const NamedValue<Enum> (&table)[N]) {
  py::enum_<Enum> e(m, name, doc);
  for (const NamedValue<Enum>& v : table) {
    std::string upper(v.name);
    for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    e.value(upper.c_str(), v.value, v.description);
  }
}

}  // namespace

void bind_control(py::module_& m) {
  bind_named_enum(m, "Mode", "Operating mode of the supervisor.", kModeNames);
  bind_named_enum(m, "FaultCause", "Why the supervisor latched FAULT.", kFaultCauseNames);
  bind_named_enum(m, "CommandStatus", "Answer of the supervisor to a command.", kCommandStatusNames);
  bind_named_enum(m, "TipLaw", "Tip targeting law: OPEN_LOOP (Eq. 4) or CLOSED_LOOP at T (Eq. 18).", kTipLawNames);
  bind_named_enum(m, "MoveOutcome", "How a tip move ended.", kMoveOutcomeNames);
  bind_named_enum(m, "WorkspaceCheck", "Where a tip target is with respect to the workspace.", kWorkspaceCheckNames);
  bind_named_enum(m, "TargetFrame", "Where a tip target is fixed: the base frame or the tissue.", kTargetFrameNames);
  bind_named_enum(m, "OpenLoopModel", "How the open loop maps a tip displacement to a goal of W.", kOpenLoopModelNames);

  py::class_<RigidProbeModel>(m, "RigidProbeModel", R"doc(
The rigid probe turned by J (base frame): T(dW) = W_0 + dW + L normalise(u_0 + G dW),
G = (I - u_0 u_0^T)(J - I) / L, L = |T_0 - W_0|; solve() is its exact inverse (Newton).)doc")
      .def(py::init([](const py::object& W0, const py::object& T0, const py::object& J) {
             RigidProbeModel model;
             if (!model.set(as_vector3(W0, "O_W0"), as_vector3(T0, "O_T0"), as_matrix3(J, "O_J")))
               throw ConfigError("RigidProbeModel: O_W0, O_T0 and O_J must be finite, O_W0 != O_T0");
             return model;
           }),
           py::arg("O_W0"), py::arg("O_T0"), py::arg("O_J"))
      .def_property_readonly("O_W0", [](const RigidProbeModel& r) { return Eigen::Vector3d(r.O_W0); })
      .def_property_readonly("O_u0", [](const RigidProbeModel& r) { return Eigen::Vector3d(r.O_u0); })
      .def_readonly("length_m", &RigidProbeModel::length_m)
      .def_property_readonly("G", [](const RigidProbeModel& r) { return Eigen::Matrix3d(r.G); })
      .def("tip", [](const RigidProbeModel& r, const py::object& dW) { return r.tip(as_vector3(dW, "O_dW")); },
           py::arg("O_dW"))
      .def("jacobian", [](const RigidProbeModel& r, const py::object& dW) { return r.jacobian(as_vector3(dW, "O_dW")); },
           py::arg("O_dW"))
      .def(
          "solve",
          [](const RigidProbeModel& r, const py::object& target, const py::object& initial) -> py::object {
            Eigen::Vector3d dW;
            if (!r.solve(as_vector3(target, "O_T_target"), as_vector3(initial, "O_dW_initial"), dW)) return py::none();
            return py::cast(dW);
          },
          py::arg("O_T_target"), py::arg("O_dW_initial"), "dW with tip(dW) = target, or None.");

  py::class_<TargetingWorkspace> workspace(m, "TargetingWorkspace", R"doc(
Where tip targets may be (base frame): a truncated cone (apex at the insertion
point, axis into the patient, half angle 20 deg = the paper's 40 deg top angle,
depth range from the apex) and the tip's mobility around its rest position
(1 cm radius at the cervix; <= 0 for no limit).)doc");
  workspace.def(py::init<>())
      .def_static(
          "around_probe",
          [](const py::object& W, const py::object& T, double wrist_to_apex, double tip_mobility_radius) {
            return TargetingWorkspace::around_probe(as_vector3(W, "W"), as_vector3(T, "T"), wrist_to_apex,
                                                    tip_mobility_radius);
          },
          py::arg("W"), py::arg("T"), py::arg("wrist_to_apex"), py::arg("tip_mobility_radius"))
      .def_readwrite("half_angle_rad", &TargetingWorkspace::half_angle_rad)
      .def_readwrite("min_depth_m", &TargetingWorkspace::min_depth_m)
      .def_readwrite("max_depth_m", &TargetingWorkspace::max_depth_m)
      .def_readwrite("tip_mobility_radius_m", &TargetingWorkspace::tip_mobility_radius_m)
      .def("validate", &TargetingWorkspace::validate)
      .def(
          "check", [](const TargetingWorkspace& w, const py::object& T) { return w.check(as_vector3(T, "T")); },
          py::arg("T"));
  vector3_property(workspace, "O_apex", &TargetingWorkspace::O_apex, "Cone apex (insertion point), m.");
  vector3_property(workspace, "O_axis", &TargetingWorkspace::O_axis, "Cone axis, unit, into the patient.");
  vector3_property(workspace, "O_tip_rest", &TargetingWorkspace::O_tip_rest, "Centre of the tip's mobility, m.");

  py::class_<MoveResult>(m, "MoveResult", "The result of a tip move (base frame, SI units).")
      .def_readonly("outcome", &MoveResult::outcome)
      .def_readonly("law", &MoveResult::law)
      .def_readonly("t_start", &MoveResult::t_start_s)
      .def_readonly("t_end", &MoveResult::t_end_s)
      .def_readonly("T_start", &MoveResult::O_T_start)
      .def_readonly("T_target", &MoveResult::O_T_target)
      .def_readonly("T_end", &MoveResult::O_T_end)
      .def_readonly("W_start", &MoveResult::O_W_start)
      .def_readonly("W_goal", &MoveResult::O_W_goal)
      .def_readonly("tip_error", &MoveResult::tip_error_m, "|T_end - T_target|, m.")
      .def_readonly("time_to_half_mm", &MoveResult::time_to_half_mm_s,
                    "From the start until |T - T_target| entered 0.5 mm for good, s (NaN: never).")
      .def_readonly("estimator_updates", &MoveResult::estimator_updates)
      .def_readonly("target_frame", &MoveResult::target_frame)
      .def_property_readonly("O_T_target_end", [](const MoveResult& r) { return Eigen::Vector3d(r.O_T_target_end); },
                             "Where the target was at the end (moved with the tissue for TargetFrame.TISSUE), m.")
      .def_readonly("identified", &MoveResult::identified, "An identification motion ran before the move.")
      .def_readonly("t_request_s", &MoveResult::t_request_s)
      .def_readonly("identification_s", &MoveResult::identification_s)
      .def_readonly("refusal", &MoveResult::refusal, "REFUSED: why J still refused the move after the motion.")
      .def_readonly("wrist_travel_max_m", &MoveResult::wrist_travel_max_m, "The largest |W - W_start|, m.");

  py::class_<IdentificationConfig>(m, "IdentificationConfig",
                                   "The identification motion before a move J would refuse (W excursions <= 2 mm).")
      .def(py::init<>())
      .def_readwrite("enabled", &IdentificationConfig::enabled)
      .def_readwrite("amplitude_m", &IdentificationConfig::amplitude_m)
      .def_readwrite("max_speed_m_s", &IdentificationConfig::max_speed_m_s)
      .def_readwrite("cycles", &IdentificationConfig::cycles);

  py::class_<TargetingConfig>(m, "TargetingConfig", "Gains and limits of the tip laws.")
      .def(py::init<>())
      .def_readwrite("closed_loop", &TargetingConfig::closed_loop)
      .def_readwrite("tip_setpoint", &TargetingConfig::tip_setpoint)
      .def_readwrite("dwell_s", &TargetingConfig::dwell_s)
      .def_readwrite("max_wrist_step_m", &TargetingConfig::max_wrist_step_m)
      .def_readwrite("min_singular_value", &TargetingConfig::min_singular_value)
      .def_readwrite("closed_loop_singular_value_ratio", &TargetingConfig::closed_loop_singular_value_ratio,
                     "A closed-loop move under way stops ILL_CONDITIONED only below this fraction of "
                     "min_singular_value (the open loop stops at min_singular_value).")
      .def_readwrite("estimator_decimation", &TargetingConfig::estimator_decimation)
      .def_readwrite("estimator_stale_periods", &TargetingConfig::estimator_stale_periods)
      .def_readwrite("max_wrist_travel_m", &TargetingConfig::max_wrist_travel_m)
      .def_readwrite("open_loop_model", &TargetingConfig::open_loop_model)
      .def_readwrite("tissue_feedforward", &TargetingConfig::tissue_feedforward)
      .def_readwrite("identification", &TargetingConfig::identification)
      .def_property(
          "fallback_J", [](const TargetingConfig& c) { return Eigen::Matrix3d(c.fallback_J); },
          [](TargetingConfig& c, const py::object& v) { c.fallback_J = as_matrix3(v, "fallback_J"); },
          "The fixed model targeting falls back to when the estimator is stale (insertion frame).");
  py::class_<MonitorConfig>(m, "MonitorConfig", "What the supervisor watches on every tick (each a latched FAULT).")
      .def(py::init<>())
      .def_readwrite("encoder_jump_margin_rad", &MonitorConfig::encoder_jump_margin_rad)
      .def_readwrite("following_error_limit_m", &MonitorConfig::following_error_limit_m)
      .def_readwrite("velocity_limit_scale", &MonitorConfig::velocity_limit_scale)
      .def_readwrite("velocity_mismatch_limit_rad_s", &MonitorConfig::velocity_mismatch_limit_rad_s)
      .def_readwrite("velocity_mismatch_ticks", &MonitorConfig::velocity_mismatch_ticks)
      .def_readwrite("brake_engage_timeout_ticks", &MonitorConfig::brake_engage_timeout_ticks)
      .def_readwrite("brake_wait_damping_nm_s_rad", &MonitorConfig::brake_wait_damping_nm_s_rad);
  py::class_<WatchdogConfig>(m, "WatchdogConfig", "The tick watchdog (periods, fraction of a period, count).")
      .def(py::init<>())
      .def_readwrite("max_tick_interval_periods", &WatchdogConfig::max_tick_interval_periods)
      .def_readwrite("overrun_tolerance", &WatchdogConfig::overrun_tolerance)
      .def_readwrite("max_consecutive_overruns", &WatchdogConfig::max_consecutive_overruns);
  bind_named_enum(m, "TickStatus", "Outcome of one control tick.", kTickStatusNames);

  py::class_<WristImpedanceGains>(m, "WristImpedanceGains",
                                  "Impedance at W: f = k_p e + k_i int(e) - k_d v_W (N/m, N/(m s), N s/m).")
      .def(py::init<>())
      .def_readwrite("stiffness_n_m", &WristImpedanceGains::stiffness_n_m)
      .def_readwrite("integral_gain_n_m_s", &WristImpedanceGains::integral_gain_n_m_s)
      .def_readwrite("damping_n_s_m", &WristImpedanceGains::damping_n_s_m)
      .def_readwrite("integral_force_limit_n", &WristImpedanceGains::integral_force_limit_n);
  py::class_<SetpointLimits>(m, "SetpointLimits", "Speed (m/s) and acceleration (m/s^2) bounds of W's set-point.")
      .def(py::init<>())
      .def_readwrite("max_speed_m_s", &SetpointLimits::max_speed_m_s)
      .def_readwrite("max_acceleration_m_s2", &SetpointLimits::max_acceleration_m_s2);
  py::class_<ControllerConfig> config(m, "ControllerConfig", "Gains and limits of the 1 kHz torque loop.");
  config.def(py::init<>())
      .def("validate", &ControllerConfig::validate)
      .def_readwrite("period_s", &ControllerConfig::period_s)
      .def_readwrite("impedance", &ControllerConfig::impedance)
      .def_readwrite("free_damping_n_s_m", &ControllerConfig::free_damping_n_s_m)
      .def_readwrite("velocity_filter_cutoff_hz", &ControllerConfig::velocity_filter_cutoff_hz)
      .def_readwrite("torque_limit_scale", &ControllerConfig::torque_limit_scale)
      .def_readwrite("adjustment", &ControllerConfig::adjustment)
      .def_readwrite("targeting", &ControllerConfig::targeting)
      .def_readwrite("watchdog", &ControllerConfig::watchdog)
      .def_readwrite("monitor", &ControllerConfig::monitor)
      .def_readwrite("flight_recorder_ticks", &ControllerConfig::flight_recorder_ticks);
  vector3_property(config, "torque_rate_limit_nm_s", &ControllerConfig::torque_rate_limit_nm_s,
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
      .def_readonly("O_T_setpoint", &TickRecord::O_T_setpoint)
      .def_readonly("I_J", &TickRecord::I_J)
      .def_readonly("move", &TickRecord::move)
      .def_readonly("estimator_fallback", &TickRecord::estimator_fallback)
      .def_readonly("brakes_engaged", &TickRecord::brakes_engaged)
      .def_readonly("brake_failure", &TickRecord::brake_failure)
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
            return s.set_wrist_goal(as_vector3(goal, "goal"));
          },
          py::arg("goal"), "Goal of W in ADJUSTMENT (base frame, m). A non-finite goal is REJECTED_INVALID.")
      .def("recover", &Supervisor::recover, py::arg("t"))
      .def(
          "attach_estimator",
          [](Supervisor& s, std::shared_ptr<JacobianEstimator> e) {
            check_not_in_use(e.get(), "Supervisor.attach_estimator");
            s.attach_estimator(std::move(e));
          },
          py::arg("estimator"),
          "Attach an estimator of J (insertion frame), updated every 10 ticks; None detaches. "
          "The supervisor shares its ownership.")
      .def("set_insertion_frame", &Supervisor::set_insertion_frame, py::arg("frame"))
      .def("capture_insertion_frame", &Supervisor::capture_insertion_frame,
           "The insertion frame of the probe as it is now (done at each enable()).")
      .def_property_readonly("insertion_frame", &Supervisor::insertion_frame, py::return_value_policy::copy)
      .def("set_workspace", &Supervisor::set_workspace, py::arg("workspace"))
      .def_property_readonly("workspace", &Supervisor::workspace, py::return_value_policy::copy)
      .def(
          "start_tip_move",
          [](Supervisor& s, const py::object& target, TipLaw law, double tolerance, double timeout,
             TargetFrame target_frame) {
            TipMoveRequest request;
            request.O_T_target = as_vector3(target, "target");
            request.law = law;
            request.tolerance_m = tolerance;
            request.timeout_s = timeout;
            request.target_frame = target_frame;
            return s.start_tip_move(request);
          },
          py::arg("target"), py::arg("law") = TipLaw::kOpenLoop, py::arg("tolerance") = 1e-4, py::arg("timeout") = 20.0,
          py::arg("target_frame") = TargetFrame::kBase,
          R"doc(Move the tip T to target (base frame, m) in ADJUSTMENT.

Refused with a CommandStatus (the robot then LOCKED where it is): no estimator,
a non-finite target (REJECTED_INVALID), outside the workspace, J too
ill-conditioned, W step too large (the last two only with
targeting.identification off: otherwise the identification motion runs first
and the move is made or ends REFUSED). The move ends on arrival (within
tolerance for the dwell time), timeout, the W travel bound or fault; see
move_result. target_frame: a base-frame target or one attached to the tissue.)doc")
      .def_property_readonly("move_result", &Supervisor::move_result, py::return_value_policy::copy)
      .def_property_readonly("move_active", &Supervisor::move_active)
      .def_property_readonly("last_workspace_check", &Supervisor::last_workspace_check)
      .def_property_readonly("jacobian_in_base", &Supervisor::jacobian_in_base, py::return_value_policy::copy)
      .def_property_readonly("jacobian_inverse_in_base", &Supervisor::jacobian_inverse_in_base,
                             py::return_value_policy::copy)
      .def_property_readonly("estimator_updates", &Supervisor::estimator_updates)
      .def_property_readonly("estimator_fallback", &Supervisor::estimator_fallback)
      .def_property_readonly("overruns", &Supervisor::overruns)
      .def_property_readonly("brake_failure", &Supervisor::brake_failure)
      .def(
          "flight_recorder",
          [](const Supervisor& s, bool dump) { return s.flight_recorder().columns(dump); }, py::arg("dump") = true,
          "The flight recorder as TickRecords (oldest first): dump=True the copy frozen at the first FAULT "
          "since recover() (empty if none), dump=False the ring as it is now.")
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
