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
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "freewrist/config/controller_config_file.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "freewrist/sim/scenario_file.hpp"
#include "freewrist/sim/session_setup.hpp"
#include "plant.hpp"

#ifndef FREEWRIST_SOURCE_SCENARIO_DIR
#define FREEWRIST_SOURCE_SCENARIO_DIR ""
#endif

namespace {

using namespace freewrist;

constexpr int kExitUsage = 2;

const char* kUsage = R"(usage: freewrist-rt [options]

Runs the supervisor (FREE / LOCKED / ADJUSTMENT, watchdog, safety filter), its
controller and an estimator of J on a backend at the gains' period (1 kHz),
woken at absolute deadlines (clock_nanosleep, CLOCK_MONOTONIC), and prints the
period jitter, overruns, dropped log records and fallback events at the end.

session
  --duration S          length of the session in seconds (default 10)
  --script NAME         demo (default): FREE while a simulated hand moves the probe
                        10 mm sideways and back, then LOCKED with a 5 N push;
                        hold: LOCKED where enabled
  --tip-move X,Y,Z      also an open-loop tip move by (X, Y, Z) mm, base frame
                        (at 70 % of the demo, 50 % of hold; needs an estimator)
backend
  --backend B           sim (default): the simulated arm in a scenario;
                        cia402-sim: the CiA 402 stack over an in-process CAN bus
                        to simulated drives around the same physics;
                        cia402:<iface>: the CiA 402 stack on SocketCAN (a real robot)
  --scenario S          orifice scenario of the simulated backends: a built-in name
                        (vagina, rectum, foam_phantom, targeting_phantom, trocar,
                        free_space) or a .toml file (default vagina)
  --cia402-config FILE  robot configuration of the CiA 402 backends (INI;
                        default: the built-in Apollo one = config/apollo_cia402.ini)
  --bus-report          print the CAN bus plan of that configuration (every frame
                        of a SYNC period, its bits nominal and with worst-case
                        stuffing, the load of each bus) and exit; cia402-sim
                        prints the load it measured per period after a run
controller
  --gains FILE          gains and limits (TOML, see config/controller.toml;
                        default: the built-in defaults, identical to that file)
  --estimator NAME      broyden (default), alam, fixed, rls, kalman, leaky-broyden,
                        fulcrum or none
  --J0 a,b,c | 9 values initial J, insertion frame (default -0.15,1,-0.15)
logging
  --log FILE            CSV log of the session (freewrist replay FILE reads it)
  --log-rate HZ         records per second (default 100, the estimator's rate)
  --ring N              log ring capacity in records, a power of two (default 4096)
  --quiet               do not print events while running
real time
  --no-rt               ask for neither SCHED_FIFO nor mlockall
  --require-rt          exit 4 unless SCHED_FIFO and mlockall (and --cpu) are granted
  --priority N          SCHED_FIFO priority, 1-99 (default 80)
  --cpu N               pin the loop's thread to CPU N

exit status: 0 ran without a FAULT, 2 bad option or file, 3 the supervisor
latched a FAULT, 4 real time required and refused, 5 the backend would not
enable, 6 the log could not be written.
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage_error(const std::string& message) {
  std::cerr << "freewrist-rt: " << message << "\n(freewrist-rt --help lists the options)\n";
  std::exit(kExitUsage);
}

std::vector<double> numbers(const std::string& option, const std::string& text) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0') usage_error(option + ": '" + text + "' is not a list of numbers");
    values.push_back(v);
  }
  return values;
}

double number(const std::string& option, const std::string& text) {
  const std::vector<double> v = numbers(option, text);
  if (v.size() != 1) usage_error(option + ": expected one number, got '" + text + "'");
  return v[0];
}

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
  std::optional<Eigen::Vector3d> tip_move_m;
  std::string backend = "sim";
  std::string scenario = "vagina";
  std::string cia402_config;
  std::string gains;
  std::string estimator = "broyden";
  Eigen::Matrix3d J0 = paper_initial_J();
  std::string log;
  double log_rate_hz = 100.0;
  std::size_t ring = 4096;
  bool quiet = false;
  RealtimeRequest realtime;
  bool require_rt = false;
  bool bus_report = false;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(arg + " needs a value");
      return argv[++i];
    };
    if (arg == "-h" || arg == "--help") {
      std::cout << kUsage;
      std::exit(0);
    } else if (arg == "--duration") {
      o.duration_s = number(arg, value());
      if (!(o.duration_s > 0.0)) usage_error("--duration: must be > 0");
    } else if (arg == "--script") {
      o.script = value();
    } else if (arg == "--tip-move") {
      const std::vector<double> v = numbers(arg, value());
      if (v.size() != 3) usage_error("--tip-move: expected X,Y,Z in mm");
      o.tip_move_m = Eigen::Vector3d(v[0], v[1], v[2]) * 1e-3;
    } else if (arg == "--backend") {
      o.backend = value();
    } else if (arg == "--scenario") {
      o.scenario = value();
    } else if (arg == "--cia402-config") {
      o.cia402_config = value();
    } else if (arg == "--gains") {
      o.gains = value();
    } else if (arg == "--estimator") {
      o.estimator = value();
    } else if (arg == "--J0") {
      const std::vector<double> v = numbers(arg, value());
      if (v.size() == 3) {
        o.J0 = Eigen::Vector3d(v[0], v[1], v[2]).asDiagonal();
      } else if (v.size() == 9) {
        o.J0 = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v.data());
      } else {
        usage_error("--J0: expected 3 (diagonal) or 9 (row-major) numbers");
      }
    } else if (arg == "--log") {
      o.log = value();
    } else if (arg == "--log-rate") {
      o.log_rate_hz = number(arg, value());
      if (!(o.log_rate_hz > 0.0)) usage_error("--log-rate: must be > 0");
    } else if (arg == "--ring") {
      const double n = number(arg, value());
      if (!(n >= 2.0) || n != std::floor(n)) usage_error("--ring: must be an integer >= 2");
      o.ring = static_cast<std::size_t>(n);
    } else if (arg == "--bus-report") {
      o.bus_report = true;
    } else if (arg == "--quiet") {
      o.quiet = true;
    } else if (arg == "--no-rt") {
      o.realtime.enabled = false;
    } else if (arg == "--require-rt") {
      o.require_rt = true;
    } else if (arg == "--priority") {
      const double p = number(arg, value());
      if (!(p >= 1.0 && p <= 99.0)) usage_error("--priority: must be in 1..99");
      o.realtime.priority = static_cast<int>(p);
    } else if (arg == "--cpu") {
      const double c = number(arg, value());
      if (!(c >= 0.0) || c != std::floor(c)) usage_error("--cpu: must be a CPU number >= 0");
      o.realtime.cpu = static_cast<int>(c);
    } else {
      usage_error("unknown option '" + arg + "'");
    }
  }
  if (o.require_rt && !o.realtime.enabled) usage_error("--require-rt and --no-rt contradict each other");
  return o;
}

std::string now_text() {
  const std::time_t t = std::time(nullptr);
  char b[64];
  std::strftime(b, sizeof b, "%Y-%m-%d %H:%M:%S %z", std::localtime(&t));
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    // ---- configuration (files, plant, estimator): may allocate and throw
    const ApolloModel model;
    const ControllerConfig gains = o.gains.empty() ? ControllerConfig{} : load_controller_config(o.gains);
    const bool simulated = is_simulated_backend(o.backend);
    std::optional<LoadedScenario> scenario;
    if (simulated) scenario = load_scenario_file(resolve_scenario_file(o.scenario, scenario_dirs()), model);
    const Cia402Config cia402 = o.cia402_config.empty() ? Cia402Config::apollo() : load_cia402_config(o.cia402_config);
    if (o.bus_report) {
      std::printf("CAN bus plan of %s at %d bit/s, SYNC every %d us:\n%s", cia402.source.c_str(), cia402.bitrate,
                  cia402.sync_period_us, cia402.bus_plan().table().c_str());
      return 0;
    }
    const SessionScript script = SessionScript::by_name(o.script, o.duration_s, o.tip_move_m);
    // In simulation the script's hand grips the probe (on a robot, the clinician's does).
    std::shared_ptr<WristEnvironment> environment;
    if (scenario) environment = with_hand(script, scenario->environment, scenario->nominal_wrist);
    std::unique_ptr<RtPlant> plant = make_plant(o.backend, SimBackendConfig{}, environment, cia402);
    Supervisor supervisor(plant->backend(), model, gains);
    std::unique_ptr<JacobianEstimator> estimator = make_estimator(o.estimator, o.J0);
    supervisor.attach_estimator(estimator.get());
    if (scenario) supervisor.set_workspace(scenario_workspace(*scenario));

    RtRunnerOptions run;
    run.duration_s = o.duration_s;
    run.realtime = o.realtime;
    run.require_realtime = o.require_rt;
    run.log_path = o.log;
    run.log_decimation = std::max(1, static_cast<int>(std::lround(1.0 / (o.log_rate_hz * gains.period_s))));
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
    std::fflush(stdout);

    // ---- the session: the loop on its real-time thread, the log on this one
    const RtReport report = run_session(*plant, supervisor, script, run);
    std::fputs(report.summary().c_str(), stdout);
    std::fputs(plant->bus_report().c_str(), stdout);
    if (!report.error.empty()) std::fprintf(stderr, "freewrist-rt: %s\n", report.error.c_str());
    return report.exit_code;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "freewrist-rt: %s\n", e.what());
    return kExitUsage;
  }
}
