#include <cmath>
#include <string>

#include "common.hpp"

#include <cstdio>
#include <string>

#include "freewrist/sim/sim_session.hpp"
#include "freewrist/rt/latency_histogram.hpp"
#include "freewrist/rt/tick_timing.hpp"

namespace freewrist {
namespace bindings {

void bind_rt(py::module_& m) {
  py::class_<TickRecords>(m, "TickRecords", R"doc(
Tick records in columns, one row per tick (read-only numpy views; base frame, SI
units): t, mode, fault, status, move (enums as int), estimator_fallback,
brakes_engaged, brake_failure (0/1), q_active, qd_filtered, q_passive, O_W, O_T,
O_W_setpoint, O_T_setpoint, O_force_at_W, tau_requested, tau_command, and I_J
(the J targeting uses, insertion frame, one row-major 3x3 per row: (N, 9)).)doc")
      .def_readonly("t", &TickRecords::t_s)
      .def_readonly("mode", &TickRecords::mode)
      .def_readonly("fault", &TickRecords::fault)
      .def_readonly("status", &TickRecords::status)
      .def_readonly("move", &TickRecords::move)
      .def_readonly("estimator_fallback", &TickRecords::estimator_fallback)
      .def_readonly("brakes_engaged", &TickRecords::brakes_engaged)
      .def_readonly("brake_failure", &TickRecords::brake_failure)
      .def_readonly("q_active", &TickRecords::q_active)
      .def_readonly("qd_filtered", &TickRecords::qd_filtered)
      .def_readonly("q_passive", &TickRecords::q_passive)
      .def_readonly("O_W", &TickRecords::O_W)
      .def_readonly("O_T", &TickRecords::O_T)
      .def_readonly("O_W_setpoint", &TickRecords::O_W_setpoint)
      .def_readonly("O_T_setpoint", &TickRecords::O_T_setpoint)
      .def_readonly("O_force_at_W", &TickRecords::O_force_at_W)
      .def_readonly("tau_requested", &TickRecords::tau_requested)
      .def_readonly("tau_command", &TickRecords::tau_command)
      .def_readonly("I_J", &TickRecords::I_J)
      .def("__len__", &TickRecords::size);

  py::class_<Trajectory, TickRecords>(m, "Trajectory", R"doc(
One row per tick of a batch run: the TickRecords, and the simulator's ground
truth O_W_true, O_T_true and O_external_force (base frame, m and N).)doc")
      .def_readonly("O_W_true", &Trajectory::O_W_true)
      .def_readonly("O_T_true", &Trajectory::O_T_true)
      .def_readonly("O_external_force", &Trajectory::O_external_force);

  py::class_<SimSession>(m, "SimSession", R"doc(
A SimBackend and the Supervisor that drives it, run N ticks at a time in C++.

SimSession(backend_config=SimBackendConfig(), controller_model=ApolloModel(),
controller_config=ControllerConfig(), environment=None (free space)).)doc")
      .def(py::init([](const SimBackendConfig& backend_config, const ApolloModel& controller_model,
                       const ControllerConfig& controller_config, std::shared_ptr<WristEnvironment> environment) {
             check_not_in_use(environment.get(), "SimSession.environment");
             return std::make_unique<SimSession>(backend_config, controller_model, controller_config,
                                                 std::move(environment));
           }),
           py::arg("backend_config") = SimBackendConfig(), py::arg("controller_model") = ApolloModel(),
           py::arg("controller_config") = ControllerConfig(), py::arg("environment") = nullptr)
      .def_property_readonly("backend", &SimSession::backend, py::return_value_policy::reference_internal)
      .def_property_readonly("supervisor", &SimSession::supervisor, py::return_value_policy::reference_internal)
      .def_property_readonly("time", &SimSession::time_s)
      .def_property_readonly("period", &SimSession::period_s)
      .def("enable", &SimSession::enable, "Enable the supervisor now (it enters LOCKED at the current W).")
      .def(
          "skip_ticks",
          [](SimSession& s, long long n) {
            if (n < 0) throw py::value_error("n: must be >= 0");
            s.skip_ticks(n);
          },
          py::arg("n"), "A late tick: time advances by n periods before the next tick (the loop stalled).")
      .def(
          "run_until_move_ends",
          [](SimSession& s, long long max_ticks) {
            if (max_ticks < 0) throw py::value_error("max_ticks: must be >= 0");
            return s.run_until_move_ends(max_ticks);
          },
          py::arg("max_ticks"),
          "Run (in C++) until the current tip move ends or max_ticks; returns the ticks run.")
      .def(
          "run",
          [](SimSession& s, long long n_ticks, const py::object& external_force) {
            if (n_ticks < 0) throw py::value_error("n_ticks: must be >= 0");
            if (external_force.is_none()) return s.run(n_ticks);
            const MatrixX3dRowMajor force = as_rows3(external_force, "external_force", true);
            return s.run(n_ticks, force);
          },
          py::arg("n_ticks"), py::arg("external_force") = py::none(),
          R"doc(Run n_ticks ticks (backend + supervisor) in C++ and return a Trajectory.

external_force (base frame, N, on the robot at W): None keeps the current one,
(3,) is constant over the run, (n_ticks, 3) gives one row per tick.)doc");

  py::class_<LatencySummary>(m, "LatencySummary", R"doc(
Order statistics of durations, nanoseconds: count, min_ns, p50_ns, p99_ns,
p999_ns, max_ns, mean_ns. The real-time runner's histograms fill it in the
loop (exact to one bin); summarize_durations fills it exactly from stored
durations.)doc")
      .def_readonly("count", &LatencySummary::count)
      .def_readonly("min_ns", &LatencySummary::min_ns)
      .def_readonly("p50_ns", &LatencySummary::p50_ns)
      .def_readonly("p99_ns", &LatencySummary::p99_ns)
      .def_readonly("p999_ns", &LatencySummary::p999_ns)
      .def_readonly("max_ns", &LatencySummary::max_ns)
      .def_readonly("mean_ns", &LatencySummary::mean_ns)
      .def("__repr__", [](const LatencySummary& s) {
        char b[256];
        std::snprintf(b, sizeof b,
                      "LatencySummary(count=%llu, min_ns=%.6g, p50_ns=%.6g, p99_ns=%.6g, p999_ns=%.6g, max_ns=%.6g, "
                      "mean_ns=%.6g)",
                      static_cast<unsigned long long>(s.count), s.min_ns, s.p50_ns, s.p99_ns, s.p999_ns, s.max_ns,
                      s.mean_ns);
        return std::string(b);
      });
  m.def(
      "time_ticks",
      [](Supervisor& supervisor, long long n_ticks, double t0, double dt) {
        if (n_ticks < 0 || n_ticks > kMaxBatchTicks)
          throw py::value_error("n_ticks: must be in [0, " + std::to_string(kMaxBatchTicks) + "], got " +
                                std::to_string(n_ticks));
        if (!(dt > 0.0) || !std::isfinite(dt)) throw py::value_error("dt: must be finite and > 0");
        Eigen::VectorXd durations(n_ticks);
        // With the GIL held: the supervisor (and its estimator) are mutated.
        time_ticks(supervisor, t0, dt, durations);
        return durations;
      },
      py::arg("supervisor"), py::arg("n_ticks"), py::arg("t0"), py::arg("dt") = 1e-3,
      "Run n_ticks ticks at t0 + k dt and return each tick's duration (ns), timed in C++.");
  m.def(
      "summarize_durations",
      [](const py::object& d) {
        const DoubleArray a = as_double_array(d, "durations");
        return summarize_durations(Eigen::Map<const Eigen::VectorXd>(a.data(), a.size()));
      },
      py::arg("durations"), "The LatencySummary of durations (ns): exact order statistics (numpy.percentile's).");
}

}  // namespace bindings
}  // namespace freewrist
