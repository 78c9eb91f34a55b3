// The real-time runner (rt/rt_runner.hpp) from Python: the very loop of
// freewrist-rt, for tests and for sessions driven from a notebook. The loop
// runs on its own C++ thread with the GIL released.
#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <string>

#include <pybind11/stl.h>

#include "common.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "plant.hpp"  // apps/freewrist_rt: the plants of freewrist-rt

namespace freewrist {
namespace bindings {

void bind_rt_runner(py::module_& m) {
  py::class_<RtReport>(m, "RtReport", "What a real-time session did (run_rt_session); summary() is freewrist-rt's.")
      .def_readonly("error", &RtReport::error)
      .def_readonly("exit_code", &RtReport::exit_code)
      .def_readonly("plant", &RtReport::plant)
      .def_readonly("period", &RtReport::period_s)
      .def_readonly("duration", &RtReport::duration_s)
      .def_readonly("ticks", &RtReport::ticks)
      .def_readonly("deadline_misses", &RtReport::deadline_misses)
      .def_readonly("skipped_deadlines", &RtReport::skipped_deadlines)
      .def_readonly("supervisor_overruns", &RtReport::supervisor_overruns)
      .def_readonly("period_stats", &RtReport::period, "Interval between successive wake-ups (LatencySummary).")
      .def_readonly("latency_stats", &RtReport::latency, "Wake-up minus deadline (LatencySummary).")
      .def_readonly("compute_stats", &RtReport::compute, "Script + tick + plant, per tick (LatencySummary).")
      .def_readonly("log_records", &RtReport::log_records)
      .def_readonly("log_dropped", &RtReport::log_dropped)
      .def_readonly("events_dropped", &RtReport::events_dropped)
      .def_readonly("fallback_events", &RtReport::fallback_events)
      .def_readonly("fallback_time", &RtReport::fallback_time_s)
      .def_readonly("estimator_updates", &RtReport::estimator_updates)
      .def_readonly("mode_changes", &RtReport::mode_changes)
      .def_readonly("final_mode", &RtReport::final_mode)
      .def_readonly("fault", &RtReport::fault)
      .def_readonly("fault_time", &RtReport::fault_time_s)
      .def_readonly("log_error", &RtReport::log_error, "Empty, or why the log is incomplete (a failed write or close).")
      .def_readonly("tip_move_requested", &RtReport::tip_move_requested)
      .def_readonly("tip_move_status", &RtReport::tip_move_status)
      .def_readonly("tip_move_start", &RtReport::tip_move_start_s)
      .def_readonly("tip_move_outcome", &RtReport::tip_move_outcome)
      .def_readonly("tip_move_error", &RtReport::tip_move_error_m)
      .def_property_readonly("tip_move_cut_by_end", &RtReport::tip_move_cut_by_end,
                             "The session ended while the tip move was under way (exit_code 7).")
      .def_property_readonly("exit_meaning", [](const RtReport& r) { return std::string(rt_exit_meaning(r.exit_code)); })
      .def_property_readonly("realtime_granted", [](const RtReport& r) { return r.realtime.summary(); })
      .def_property_readonly("realtime_warnings", [](const RtReport& r) { return r.realtime.warnings; })
      .def("summary", &RtReport::summary)
      .def("__repr__", [](const RtReport& r) { return r.summary(); });

  py::class_<SceneRing>(m, "SceneRing", "A tissue ring drawn as a circle in the MCAP log's 3-D scene (base frame).")
      .def(py::init([](const std::string& name, const py::object& centre, const py::object& normal, double radius) {
             SceneRing r;
             r.name = name;
             r.O_centre_m = as_vector3(centre, "O_centre_m");
             r.O_normal = as_vector3(normal, "O_normal");
             if (!(r.O_normal.norm() > 0.0)) throw ConfigError("SceneRing.O_normal: must not be zero");
             if (!(radius > 0.0)) throw ConfigError("SceneRing.radius_m: must be > 0");
             r.radius_m = radius;
             return r;
           }),
           py::arg("name"), py::arg("O_centre_m"), py::arg("O_normal"), py::arg("radius_m") = 0.01)
      .def_readonly("name", &SceneRing::name)
      .def_property_readonly("O_centre_m", [](const SceneRing& r) { return Eigen::Vector3d(r.O_centre_m); })
      .def_property_readonly("O_normal", [](const SceneRing& r) { return Eigen::Vector3d(r.O_normal); })
      .def_readonly("radius_m", &SceneRing::radius_m);

  m.def(
      "mcap_schemas",
      []() {
        py::dict out;
        const auto& schemas = mcap_schemas();
        for (std::size_t i = 0; i < schemas.size(); ++i)
          out[py::str(mcap_topics()[i])] = py::make_tuple(schemas[i].name, schemas[i].json_schema);
        return out;
      },
      "The MCAP log's topics -> (schema name, JSON schema text), as freewrist-rt writes them (docs/logs.md).");

  m.def(
      "run_rt_session",
      [](const std::string& backend, std::shared_ptr<WristEnvironment> environment,
         const ControllerConfig& controller_config, std::shared_ptr<JacobianEstimator> estimator,
         const py::object& workspace, const std::string& script, double duration, const py::object& tip_move,
         const std::string& log, double log_rate, bool realtime, bool require_realtime, int priority, int cpu,
         bool lock_memory, bool print_events, const std::string& mcap, const py::object& scene_rings) {
        std::optional<Eigen::Vector3d> move;
        if (!tip_move.is_none()) move = as_vector3(tip_move, "tip_move");
        const SessionScript steps = SessionScript::by_name(script, duration, move);
        const std::shared_ptr<WristEnvironment> inner_environment = environment;
        if (is_simulated_backend(backend))  // the script's simulated hand grips the probe
          environment = with_hand(steps, std::move(environment),
                                  Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad()));
        std::unique_ptr<RtPlant> plant = make_plant(backend, SimBackendConfig{}, std::move(environment));
        Supervisor supervisor(plant->backend(), ApolloModel{}, controller_config);
        if (estimator) supervisor.attach_estimator(estimator);
        if (!workspace.is_none()) supervisor.set_workspace(cast_argument<TargetingWorkspace>(workspace, "workspace", "a TargetingWorkspace or None"));
        RtRunnerOptions options;
        options.duration_s = duration;
        options.realtime.enabled = realtime || require_realtime;
        options.realtime.priority = priority;
        options.realtime.cpu = cpu;
        options.realtime.lock_memory = lock_memory;
        options.require_realtime = require_realtime;
        options.log_path = log;
        options.mcap_path = mcap;
        if (!scene_rings.is_none())
          options.mcap_scene.rings =
              cast_argument<std::vector<SceneRing>>(scene_rings, "scene_rings", "a list of SceneRing or None");
        options.log_decimation = log_decimation_for(log_rate, controller_config.period_s, "run_rt_session.log_rate");
        options.log_comment = "freewrist.run_rt_session, backend " + backend + ", script " + script;
        options.console = print_events ? stdout : nullptr;
        // The loop mutates the estimator and the environment with the GIL
        // released: both are claimed, and their bound methods refuse meanwhile.
        const InUseClaim estimator_claim(estimator.get(), "run_rt_session.estimator", "run_rt_session");
        const InUseClaim environment_claim(inner_environment.get(), "run_rt_session.environment", "run_rt_session");
        py::gil_scoped_release release;
        return run_session(*plant, supervisor, steps, options);
      },
      py::arg("backend") = "sim", py::arg("environment") = nullptr,
      py::arg("controller_config") = ControllerConfig(), py::arg("estimator") = nullptr,
      py::arg("workspace") = py::none(), py::arg("script") = "demo", py::arg("duration") = 10.0,
      py::arg("tip_move") = py::none(), py::arg("log") = "", py::arg("log_rate") = 100.0,
      py::arg("realtime") = false, py::arg("require_realtime") = false, py::arg("priority") = 80,
      py::arg("cpu") = -1, py::arg("lock_memory") = true, py::arg("print_events") = false, py::arg("mcap") = "",
      py::arg("scene_rings") = py::none(), R"doc(
One session of the real-time runner (what freewrist-rt runs), blocking for
`duration` seconds of wall time: the supervisor, its controller and the
estimator on `backend` ("sim", "cia402-sim", "cia402:<iface>") woken at
absolute 1 kHz deadlines, the script ("demo": FREE with a push, LOCKED with
a push, then an optional open-loop tip move by `tip_move` (m, base frame);
"hold"), the log (CSV that freewrist.replay reads) and the MCAP log (`mcap`:
Foxglove, freewrist replay / view; `scene_rings`: SceneRing list drawn in its
3-D scene) written on this thread.
realtime=True asks for SCHED_FIFO (priority, cpu) and, with lock_memory,
mlockall (undone afterwards) for the loop; by default it runs without.
Returns an RtReport.)doc");
}

}  // namespace bindings
}  // namespace freewrist
