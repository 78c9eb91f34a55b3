// freewrist-rt: the supervisor, its controller and an estimator of J on a
// backend at 1 kHz, woken at absolute deadlines, under SCHED_FIFO with locked
// memory when the system grants them (docs/rt.md).
//
// It is also the example of a robot's real-time process linking the library
// (apps/CMakeLists.txt says which layers a robot's own process links):
// everything below is configuration (files, plant, estimator, script); the
// plants are in plant.hpp; the loop itself is freewrist::run_session
// (include/freewrist/rt/rt_runner.hpp).
//
//   freewrist-rt --duration 10 --scenario vagina --log out.csv
//   freewrist replay out.csv            # the estimators over the recorded W, T
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "freewrist/config/controller_config_file.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "freewrist/sim/scenario_file.hpp"
#include "freewrist/estimation/estimator_registry.hpp"
#include "freewrist/sim/session_setup.hpp"
#include "freewrist/sim/tissue/elements.hpp"
#include "plant.hpp"

#ifndef FREEWRIST_VERSION
#define FREEWRIST_VERSION "unknown"
#endif
#ifndef FREEWRIST_SOURCE_SCENARIO_DIR
#define FREEWRIST_SOURCE_SCENARIO_DIR ""
#endif

namespace {

// --estimator: the registry's names, or none (the fixed fallback_J only).
constexpr const char* kNoEstimator = "none";
std::vector<std::string> session_estimator_names() {
  std::vector<std::string> names = freewrist::estimator_names();
  names.emplace_back(kNoEstimator);
  return names;
}

using namespace freewrist;

constexpr const char* kDescription = R"(Runs the supervisor (FREE / LOCKED / ADJUSTMENT, watchdog, safety filter), its
controller and an estimator of J on a backend at the gains' period (1 kHz),
woken at absolute deadlines (clock_nanosleep, CLOCK_MONOTONIC), and prints the
period jitter, overruns, dropped log records and fallback events at the end.
Options take their value as --opt VALUE or --opt=VALUE.)";

constexpr const char* kFooter = R"(exit status: 0 ran without a FAULT, 2 bad option or file, 3 the supervisor
latched a FAULT, 4 real time required and refused, 5 the backend would not
enable, 6 the log or the JSON summary could not be written whole, 7 the session
ended while the tip move was still under way (when several apply: 3, then 6,
then 7).)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

std::string executable_dir() {
  char buffer[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buffer, sizeof buffer - 1);
  if (n <= 0) return ".";
  std::string path(buffer, static_cast<std::size_t>(n));
  return path.substr(0, path.find_last_of('/'));
}

/// Where built-in scenarios are looked up: $FREEWRIST_SCENARIO_PATH (':'-separated),
/// the installed share/freewrist/scenarios next to the executable, the source tree.
std::vector<std::string> scenario_dirs() {
  std::vector<std::string> dirs;
  if (const char* env = std::getenv("FREEWRIST_SCENARIO_PATH")) {
    std::stringstream in(env);
    std::string dir;
    while (std::getline(in, dir, ':'))
      if (!dir.empty()) dirs.push_back(dir);
  }
  dirs.push_back(executable_dir() + "/../share/freewrist/scenarios");
  if (*FREEWRIST_SOURCE_SCENARIO_DIR) dirs.emplace_back(FREEWRIST_SOURCE_SCENARIO_DIR);
  return dirs;
}

struct Options {
  double duration_s = 10.0;
  std::string script = "demo";
  std::vector<double> tip_move_mm;  // empty: none
  std::string backend = "sim";
  std::string scenario = "vagina";
  std::string cia402_config;
  std::string gains;
  std::string estimator = "broyden";
  std::vector<double> J0;  // empty: the paper's
  std::string log;
  std::string mcap;
  double log_rate_hz = 100.0;
  std::uint64_t ring = 4096;
  std::string json;
  bool quiet = false;
  bool no_rt = false;
  bool require_rt = false;
  bool bus_report = false;
  int priority = 80;
  int cpu = -1;
};

// ---- validators: each names what it wants; CLI11 prefixes the option's name.
const CLI::Validator kFinite(
    [](std::string& text) {
      double v = 0.0;
      if (!CLI::detail::lexical_cast(text, v) || !std::isfinite(v)) return std::string("must be a finite number");
      return std::string();
    },
    "");

CLI::Validator range(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) {
        double v = 0.0;
        std::ostringstream os;
        os << "must be a number in [" << lo << ", " << hi << "], got '" << text << "'";
        if (!CLI::detail::lexical_cast(text, v) || !(v >= lo && v <= hi)) return os.str();
        return std::string();
      },
      "");
}

const CLI::Validator kPowerOfTwoRing(
    [](std::string& text) {
      std::uint64_t n = 0;
      std::ostringstream os;
      os << "must be a power of two from 2 to " << kMaxLogRingCapacity << " records, got '" << text << "'";
      if (!CLI::detail::lexical_cast(text, n) || n < 2 || n > kMaxLogRingCapacity || (n & (n - 1)) != 0)
        return os.str();
      return std::string();
    },
    "");

/// The command line. Options are grouped as --help prints them; a new option
/// is one add_option/add_flag in its group.
void add_options(CLI::App& app, Options& o) {
  const std::string session = "session", backend = "backend", controller = "controller", logging = "logging",
                    realtime = "real time";
  app.add_option("--duration", o.duration_s, "length of the session in seconds (default 10)")
      ->type_name("S")->check(kFinite)->check(range(1e-3, kMaxSessionDurationS))->group(session);
  app.add_option("--script", o.script,
                 "demo (default): FREE while a simulated hand moves the probe 10 mm sideways and back, then LOCKED "
                 "with a 5 N push; hold: LOCKED where enabled")
      ->type_name("NAME")->check(CLI::IsMember({"demo", "hold"}))->group(session);
  app.add_option("--tip-move", o.tip_move_mm,
                 "also an open-loop tip move by (X, Y, Z) mm, base frame (at 70 % of the demo, 50 % of hold; "
                 "needs an estimator)")
      ->type_name("X,Y,Z")->delimiter(',')->expected(3)->check(kFinite)->check(range(-1000.0, 1000.0))
      ->group(session);
  app.add_option("--backend", o.backend,
                 "sim (default): the simulated arm in a scenario; cia402-sim: the CiA 402 stack over an in-process "
                 "CAN bus to simulated drives around the same physics; cia402:<iface>: the CiA 402 stack on SocketCAN "
                 "(a real robot)")
      ->type_name("B")->group(backend);
  app.add_option("--scenario", o.scenario,
                 "orifice scenario of the simulated backends: a built-in name (vagina, rectum, foam_phantom, "
                 "targeting_phantom, trocar, free_space) or a .toml file (default vagina)")
      ->type_name("S")->group(backend);
  app.add_option("--cia402-config", o.cia402_config,
                 "robot configuration of the CiA 402 backends (INI; default: the built-in Apollo one = "
                 "config/apollo_cia402.ini)")
      ->type_name("FILE")->group(backend);
  app.add_flag("--bus-report", o.bus_report,
               "print the CAN bus plan of that configuration (every frame of a SYNC period, its bits nominal and "
               "with worst-case stuffing, the load of each bus) and exit; cia402-sim prints the load it measured per "
               "period after a run")
      ->group(backend);
  app.add_option("--gains", o.gains,
                 "gains and limits (TOML, see config/controller.toml; default: the built-in defaults, identical to "
                 "that file)")
      ->type_name("FILE")->group(controller);
  app.add_option("--estimator", o.estimator,
                 "broyden (default), alam, fixed, rls, kalman, leaky-broyden, fulcrum, tissue-motion or none")
      ->type_name("NAME")->check(CLI::IsMember(session_estimator_names()))->group(controller);
  app.add_option("--J0", o.J0, "initial J, insertion frame: 3 (diagonal) or 9 (row-major) numbers (default -0.15,1,-0.15)")
      ->type_name("a,b,c|9 values")->delimiter(',')->expected(3, 9)->check(kFinite)->group(controller);
  app.add_option("--log", o.log, "CSV log of the session (freewrist replay FILE reads it)")
      ->type_name("FILE")->group(logging);
  app.add_option("--mcap", o.mcap,
                 "MCAP log of the session: joint states, W, T, J, modes, events, frames and the scene (Foxglove "
                 "opens it; freewrist replay and freewrist view read it; docs/logs.md)")
      ->type_name("FILE")->group(logging);
  app.add_option("--log-rate", o.log_rate_hz, "records per second (default 100, the estimator's rate; at most one per tick)")
      ->type_name("HZ")->check(kFinite)->group(logging);
  app.add_option("--ring", o.ring, "log ring capacity in records, a power of two (default 4096)")
      ->type_name("N")->check(kPowerOfTwoRing)->group(logging);
  app.add_option("--json", o.json,
                 "also write the summary as JSON: every figure it prints, the exit code and its meaning")
      ->type_name("FILE")->group(logging);
  app.add_flag("--quiet", o.quiet, "do not print events while running")->group(logging);
  CLI::Option* no_rt = app.add_flag("--no-rt", o.no_rt, "ask for neither SCHED_FIFO nor mlockall")->group(realtime);
  app.add_flag("--require-rt", o.require_rt, "exit 4 unless SCHED_FIFO and mlockall (and --cpu) are granted")
      ->group(realtime)->excludes(no_rt);
  app.add_option("--priority", o.priority, "SCHED_FIFO priority, 1-99 (default 80)")
      ->type_name("N")->check(CLI::Range(1, 99))->group(realtime);
  app.add_option("--cpu", o.cpu, "pin the loop's thread to CPU N")
      ->type_name("N")->check(CLI::Range(0, CPU_SETSIZE - 1))->group(realtime);
}

/// Parses the command line; returns -1 to go on, else the exit status.
int parse(int argc, char** argv, Options& o) {
  CLI::App app(kDescription, "freewrist-rt");
  app.footer(kFooter);
  app.set_version_flag("--version", std::string("freewrist-rt ") + FREEWRIST_VERSION);
  app.allow_extras();  // reported below as "unknown option"
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::CallForVersion&) {
    std::cout << "freewrist-rt " << FREEWRIST_VERSION << "\n";
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << "freewrist-rt: " << e.what() << "\n(freewrist-rt --help lists the options)\n";
    return kRtExitUsage;
  }
  if (!app.remaining().empty()) {
    const std::string first = app.remaining().front();
    std::cerr << "freewrist-rt: " << (first.rfind("-", 0) == 0 ? "unknown option '" : "unexpected argument '")
              << first << "'\n(freewrist-rt --help lists the options)\n";
    return kRtExitUsage;
  }
  return -1;
}

/// The scenario's rings for the MCAP log's 3-D scene (circles across the canal).
McapScene scene_of(const LoadedScenario& scenario) {
  McapScene scene;
  scene.description = scenario.spec.scenario.name;
  for (const auto& [name, element] : scenario.elements) {
    if (const auto* ring = dynamic_cast<const RingElement*>(element.get())) {
      SceneRing r;
      r.name = name;
      r.O_centre_m = ring->anchor().rest_point();
      r.O_normal = scenario.nominal_axis;
      scene.rings.push_back(r);
    }
  }
  return scene;
}

std::string now_text() {
  const std::time_t t = std::time(nullptr);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S %z", std::localtime(&t));
  return b;
}

nlohmann::ordered_json latency_json(const LatencySummary& s) {
  return {{"count", s.count}, {"p50_us", s.p50_ns * 1e-3}, {"p99_us", s.p99_ns * 1e-3},
          {"p999_us", s.p999_ns * 1e-3}, {"max_us", s.max_ns * 1e-3}, {"mean_us", s.mean_ns * 1e-3}};
}

/// The summary as JSON: every figure RtReport::summary() prints, the exit code and its meaning.
nlohmann::ordered_json report_json(const RtReport& r, const Options& o, int exit_code) {
  nlohmann::ordered_json j;
  j["exit_code"] = exit_code;
  j["exit_meaning"] = rt_exit_meaning(exit_code);
  j["error"] = r.error;
  j["plant"] = r.plant;
  j["scenario"] = o.scenario;
  j["estimator"] = o.estimator;
  j["script"] = o.script;
  j["duration_s"] = r.duration_s;
  j["rate_hz"] = r.period_s > 0 ? 1.0 / r.period_s : 0.0;
  j["ticks"] = r.ticks;
  j["realtime"] = {{"requested", r.requested.enabled}, {"fifo", r.realtime.fifo},
                   {"priority", r.realtime.priority}, {"memory_locked", r.realtime.memory_locked},
                   {"cpu", r.realtime.cpu}, {"summary", r.realtime.summary()},
                   {"warnings", r.realtime.warnings}};
  j["period"] = latency_json(r.period);
  j["wake_up_latency"] = latency_json(r.latency);
  j["tick_compute"] = latency_json(r.compute);
  j["deadline_misses"] = r.deadline_misses;
  j["skipped_deadlines"] = r.skipped_deadlines;
  j["supervisor_overruns"] = r.supervisor_overruns;
  j["log"] = {{"path", o.log}, {"records_written", r.log_records}, {"records_dropped", r.log_dropped},
              {"events_dropped", r.events_dropped}, {"error", r.log_error}};
  j["estimator_updates"] = r.estimator_updates;
  j["fallback_events"] = r.fallback_events;
  j["fallback_time_s"] = r.fallback_time_s;
  j["final_mode"] = to_string(r.final_mode);
  j["fault"] = to_string(r.fault);
  j["fault_time_s"] = r.fault != FaultCause::kNone ? nlohmann::ordered_json(r.fault_time_s) : nlohmann::ordered_json();
  if (r.tip_move_requested)
    j["tip_move"] = {{"status", to_string(r.tip_move_status)}, {"start_s", r.tip_move_start_s},
                     {"outcome", to_string(r.tip_move_outcome)}, {"tip_error_mm", r.tip_move_error_m * 1e3},
                     {"cut_by_session_end", r.tip_move_cut_by_end()}};
  else
    j["tip_move"] = nullptr;
  return j;
}

/// Writes the JSON summary whole into f (opened before the session) and closes
/// it; false and a message when it cannot.
bool write_json(std::FILE* f, const std::string& path, const nlohmann::ordered_json& j) {
  const std::string text = j.dump(2) + "\n";
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0;
  const int error_number = errno;
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    std::fprintf(stderr, "freewrist-rt: --json: writing '%s' failed: %s\n", path.c_str(), std::strerror(error_number));
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (const int status = parse(argc, argv, o); status >= 0) return status;
  // The JSON summary's file is opened first: a path that cannot be written is
  // a bad option (exit 2) before anything runs, not a lost summary after.
  std::FILE* json_file = nullptr;
  if (!o.json.empty()) {
    json_file = std::fopen(o.json.c_str(), "w");
    if (!json_file) {
      std::fprintf(stderr, "freewrist-rt: --json: cannot open '%s' for writing: %s\n", o.json.c_str(),
                   std::strerror(errno));
      return kRtExitUsage;
    }
  }
  const auto refuse = [&](const std::string& message) {
    std::fprintf(stderr, "freewrist-rt: %s\n", message.c_str());
    if (json_file) {
      RtReport none;
      none.error = message;
      write_json(json_file, o.json, report_json(none, o, kRtExitUsage));
    }
    return kRtExitUsage;
  };
  try {
    // ---- configuration (files, plant, estimator): may allocate and throw
    const ApolloModel model;
    const bool simulated = is_simulated_backend(o.backend);
    ControllerConfig gains = o.gains.empty() ? ControllerConfig{} : load_controller_config(o.gains);
    // A simulated plant on a shared machine: the robot's watchdog (3 periods)
    // latches on any stall of the VM; with no --gains the simulation runs with
    // the shared-machine one, and says so.
    const bool shared_machine_watchdog_used = simulated && o.gains.empty();
    if (shared_machine_watchdog_used) gains.watchdog = shared_machine_watchdog();
    std::optional<LoadedScenario> scenario;
    if (simulated) scenario = load_scenario_file(resolve_scenario_file(o.scenario, scenario_dirs()), model);
    const Cia402Config cia402 = o.cia402_config.empty() ? Cia402Config::apollo() : load_cia402_config(o.cia402_config);
    if (o.bus_report) {
      std::printf("CAN bus plan of %s at %d bit/s, SYNC every %d us:\n%s", cia402.source.c_str(), cia402.bitrate,
                  cia402.sync_period_us, cia402.bus_plan().table().c_str());
      return 0;
    }
    std::optional<Eigen::Vector3d> tip_move_m;
    if (!o.tip_move_mm.empty()) tip_move_m = Eigen::Vector3d(o.tip_move_mm[0], o.tip_move_mm[1], o.tip_move_mm[2]) * 1e-3;
    Eigen::Matrix3d J0 = paper_initial_J();
    if (o.J0.size() == 3) J0 = Eigen::Vector3d(o.J0[0], o.J0[1], o.J0[2]).asDiagonal();
    if (o.J0.size() == 9) J0 = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(o.J0.data());
    if (!o.J0.empty() && o.J0.size() != 3 && o.J0.size() != 9)
      throw ConfigError("--J0: expected 3 (diagonal) or 9 (row-major) numbers, got " + std::to_string(o.J0.size()));
    const SessionScript script = SessionScript::by_name(o.script, o.duration_s, tip_move_m);
    // In simulation the script's hand grips the probe (on a robot, the clinician's does).
    std::shared_ptr<WristEnvironment> environment;
    if (scenario) environment = with_hand(script, scenario->environment, scenario->nominal_wrist);
    std::unique_ptr<RtPlant> plant = make_plant(o.backend, SimBackendConfig{}, environment, cia402);
    Supervisor supervisor(plant->backend(), model, gains);
    std::unique_ptr<JacobianEstimator> estimator = o.estimator == kNoEstimator ? nullptr : make_estimator(o.estimator, J0);
    supervisor.attach_estimator(estimator.get());
    if (scenario) supervisor.set_workspace(scenario_workspace(*scenario));

    RtRunnerOptions run;
    run.duration_s = o.duration_s;
    run.realtime.enabled = !o.no_rt;
    run.realtime.priority = o.priority;
    run.realtime.cpu = o.cpu;
    run.require_realtime = o.require_rt;
    run.log_path = o.log;
    run.mcap_path = o.mcap;
    run.model = model;
    if (scenario) run.mcap_scene = scene_of(*scenario);
    run.log_decimation = log_decimation_for(o.log_rate_hz, gains.period_s, "--log-rate");
    run.log_ring_capacity = o.ring;
    run.console = o.quiet ? nullptr : stdout;
    run.stop = &g_stop;
    std::ostringstream comment;
    comment << "freewrist-rt log, " << now_text() << "\n"
            << "backend " << plant->name() << ", scenario " << (scenario ? scenario->source : "(none: real robot)")
            << ", gains " << (o.gains.empty() ? "(built-in defaults)" : o.gains) << ", estimator " << o.estimator
            << ", script " << o.script << "\n"
            << "period " << gains.period_s * 1e3 << " ms, one record every " << run.log_decimation
            << " ticks; positions in the robot base frame (m), joints (rad), torques (N m)\n";
    run.log_comment = comment.str();

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    std::printf("freewrist-rt: %.3f s on %s%s%s, estimator %s, script %s%s%s\n", o.duration_s, plant->name().c_str(),
                scenario ? " in " : "", scenario ? scenario->spec.scenario.name.c_str() : "", o.estimator.c_str(),
                o.script.c_str(), o.log.empty() ? "" : ", log ", o.log.c_str());
    if (shared_machine_watchdog_used)
      std::printf("watchdog: %.0f periods, %d late ticks in a row (a simulated plant without --gains: the "
                  "shared-machine tolerance of config/vm_gains.toml; the robot's is 3 and 5, config/controller.toml)\n",
                  gains.watchdog.max_tick_interval_periods, gains.watchdog.max_consecutive_overruns);
    if (!o.mcap.empty()) std::printf("freewrist-rt: MCAP log %s (Foxglove; freewrist replay / view)\n", o.mcap.c_str());
    std::fflush(stdout);

    // ---- the session: the loop on its real-time thread, the log on this one
    const RtReport report = run_session(*plant, supervisor, script, run);
    std::fputs(report.summary().c_str(), stdout);
    const std::string bus_report = plant->bus_report();
    std::fputs(bus_report.c_str(), stdout);
    if (!report.error.empty()) std::fprintf(stderr, "freewrist-rt: %s\n", report.error.c_str());
    if (!report.log_error.empty()) std::fprintf(stderr, "freewrist-rt: log: %s\n", report.log_error.c_str());
    int exit_code = report.exit_code;
    nlohmann::ordered_json summary = report_json(report, o, exit_code);
    summary["bus_report"] = bus_report;  // cia402-sim: the measured load per period (text), else empty
    if (json_file && !write_json(json_file, o.json, summary)) {
      // The JSON itself says 0..7; a summary that could not be written is exit 6
      // unless a FAULT (3) already says more.
      if (exit_code != kRtExitFault) exit_code = kRtExitLogFailed;
    }
    if (std::fflush(stdout) != 0 && exit_code == kRtExitOk) exit_code = kRtExitLogFailed;
    return exit_code;
  } catch (const ConfigError& e) {
    return refuse(e.what());
  } catch (const std::bad_alloc&) {
    return refuse("out of memory while reading the configuration (a file too large?)");
  } catch (const std::exception& e) {
    return refuse(e.what());
  }
}
