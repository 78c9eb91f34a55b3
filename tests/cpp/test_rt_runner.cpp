// The real-time runner's parts and short real sessions on the simulated arm:
// histograms, the log format, the script, deadline misses and the skipping
// policy, the supervisor's watchdog given real time, the estimator's fallback
// reported, plants and their errors. No test asserts a timing: sessions run
// without SCHED_FIFO and with a watchdog that tolerates a stalled machine,
// except where a stall is made on purpose.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/rt/latency_histogram.hpp"
#include "freewrist/rt/rt_log.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "freewrist/rt/session_setup.hpp"

namespace freewrist {
namespace {

ControllerConfig tolerant() {
  ControllerConfig c;
  c.watchdog.max_tick_interval_periods = 500.0;
  c.watchdog.max_consecutive_overruns = 1000000;
  return c;
}

RtRunnerOptions quiet(double duration_s) {
  RtRunnerOptions o;
  o.duration_s = duration_s;
  o.realtime.enabled = false;
  o.console = nullptr;
  return o;
}

std::string temp_path(const std::string& name) {
  return (::testing::TempDir().empty() ? std::string("/tmp/") : ::testing::TempDir()) + name;
}

int count_columns(const std::string& line) {
  int n = 1;
  for (char c : line) n += c == ',';
  return n;
}

// ---------------------------------------------------------------- parts

TEST(LatencyHistogram, QuantilesAreExactToOneBin) {
  LatencyHistogram h(1'000'000, 1'000);
  for (int i = 1; i <= 1000; ++i) h.add(i * 1000);  // 1 .. 1000 us
  const LatencySummary s = h.summary();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_NEAR(s.p50_ns, 500e3, 1e3);
  EXPECT_NEAR(s.p99_ns, 990e3, 1e3);
  EXPECT_NEAR(s.p999_ns, 999e3, 1e3);
  EXPECT_DOUBLE_EQ(s.max_ns, 1000e3);
  EXPECT_DOUBLE_EQ(s.min_ns, 1e3);
  EXPECT_NEAR(s.mean_ns, 500.5e3, 1e-6);
  h.add(5'000'000);  // beyond the range: counted in the last bin, max exact
  EXPECT_DOUBLE_EQ(h.summary().max_ns, 5e6);
  h.clear();
  EXPECT_EQ(h.summary().count, 0u);
  EXPECT_THROW(LatencyHistogram(10, 0), ConfigError);
}

TEST(RtLog, EveryRowHasTheHeadersColumnsAndReplaysColumnsAreThere) {
  const std::string header = rt_log_header();
  for (const char* column : {"t,", ",W_x,", ",W_y,", ",W_z,", ",T_x,", ",T_y,", ",T_z,", ",q1,", ",q6,"})
    EXPECT_NE(header.find(column), std::string::npos) << column;
  RtLogRecord r;
  r.t_s = 1.23;
  r.tick.O_W = Eigen::Vector3d(0.1, -0.2, 0.3);
  r.tick.mode = Mode::kFree;
  char row[1024];
  const int n = format_rt_log_row(r, row, sizeof row);
  ASSERT_GT(n, 0);
  const std::string text(row, static_cast<std::size_t>(n));
  EXPECT_EQ(count_columns(text), count_columns(header));
  EXPECT_EQ(text.rfind("1.230000,", 0), 0u);
  EXPECT_NE(text.find(",FREE,"), std::string::npos);
  EXPECT_NE(text.find("0.100000000,-0.200000000,0.300000000"), std::string::npos);
  // Truncation never overruns the buffer.
  char tiny[8];
  EXPECT_EQ(format_rt_log_row(r, tiny, sizeof tiny), 7);
}

TEST(RtLog, EventsReadAsSentences) {
  RtEvent e;
  e.t_s = 1.5;
  e.kind = RtEventKind::kFallbackStarted;
  EXPECT_EQ(format_rt_event(e), "[   1.500 s] estimator stale: targeting falls back to the fixed J (targeting.fallback_J)");
  e.kind = RtEventKind::kFault;
  e.code = static_cast<int>(FaultCause::kWatchdog);
  EXPECT_NE(format_rt_event(e).find("FAULT latched: watchdog"), std::string::npos);
}

TEST(SessionScript, StepsAreSortedAndNamed) {
  const SessionScript demo = SessionScript::demo(10.0, Eigen::Vector3d(0.0, 0.001, 0.0));
  double last = 0.0;
  for (const ScriptStep& s : demo.steps()) {
    EXPECT_GE(s.t_s, last);
    last = s.t_s;
    EXPECT_FALSE(s.label.empty());
  }
  EXPECT_EQ(demo.steps().back().action, ScriptAction::kTipMove);
  EXPECT_TRUE(SessionScript::hold().steps().empty());
  EXPECT_THROW(SessionScript::by_name("dance", 1.0), ConfigError);
}

TEST(Plants, BackendSpecsAndTheirErrors) {
  EXPECT_EQ(make_plant("sim", SimBackendConfig{}, nullptr)->name(), "sim");
  EXPECT_EQ(make_plant("cia402-sim", SimBackendConfig{}, nullptr)->name(), "cia402-sim");
  try {
    make_plant("cia402:freewrist-no-such-can", SimBackendConfig{}, nullptr);
    FAIL() << "a missing CAN interface was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("freewrist-no-such-can"), std::string::npos) << e.what();
  }
  EXPECT_THROW(make_plant("cia402:", SimBackendConfig{}, nullptr), ConfigError);
  EXPECT_THROW(make_plant("ethercat", SimBackendConfig{}, nullptr), ConfigError);
  EXPECT_EQ(make_estimator("none", Eigen::Matrix3d::Identity()), nullptr);
  for (const std::string& name : estimator_names()) {
    if (name == "none") continue;
    EXPECT_NE(make_estimator(name, Eigen::Vector3d(-0.2, 1.0, -0.2).asDiagonal()), nullptr) << name;
  }
  EXPECT_THROW(make_estimator("oracle", Eigen::Matrix3d::Identity()), ConfigError);
}

// ---------------------------------------------------------------- sessions

/// Broyden, except that its calls number first..last are rejected (a glitching tracker).
class FlakyEstimator final : public JacobianEstimator {
 public:
  FlakyEstimator(int first, int last)
      : JacobianEstimator("FlakyEstimator", Eigen::Vector3d(-0.2, 1.0, -0.2).asDiagonal(), 1e-4, {}),
        broyden_(Eigen::Vector3d(-0.2, 1.0, -0.2).asDiagonal()),
        first_(first),
        last_(last) {}
  const char* name() const noexcept override { return "flaky"; }
  EstimatorStatus update(const Eigen::Vector3d& dW, const Eigen::Vector3d& dT) noexcept override {
    ++calls_;
    if (calls_ >= first_ && calls_ <= last_) return EstimatorStatus::kRejected;
    const EstimatorStatus status = broyden_.update(dW, dT);
    J_ = broyden_.J();
    return status;
  }
  std::unique_ptr<JacobianEstimator> clone() const override { return std::make_unique<FlakyEstimator>(*this); }

 private:
  BroydenEstimator broyden_;
  int first_, last_;
  int calls_ = 0;
};

TEST(RtSession, ADemoSessionOnTheSimulatorLogsWhatReplayReadsAndReportsTheFallback) {
  std::unique_ptr<RtPlant> plant = make_plant("sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  FlakyEstimator estimator(30, 60);  // calls 30-60 (0.3-0.6 s at 100 Hz) rejected
  supervisor.attach_estimator(&estimator);
  RtRunnerOptions options = quiet(1.2);
  options.log_path = temp_path("freewrist_rt_session.csv");
  options.log_comment = "test session\nsecond line";
  const RtReport report = run_session(*plant, supervisor, SessionScript::demo(1.2), options);
  EXPECT_TRUE(report.error.empty()) << report.error;
  EXPECT_EQ(report.exit_code, 0) << report.summary();
  EXPECT_EQ(report.fault, FaultCause::kNone);
  EXPECT_GT(report.ticks, 100u);  // no timing asserted: a stalled machine skips deadlines
  EXPECT_EQ(report.ticks + report.skipped_deadlines, 1200u);
  EXPECT_EQ(report.fallback_events, 1u) << report.summary();
  EXPECT_GT(report.fallback_time_s, 0.2);
  EXPECT_GE(report.mode_changes, 2u);  // FREE, then LOCKED
  EXPECT_EQ(supervisor.mode(), Mode::kDisabled);
  EXPECT_EQ(report.log_dropped, 0u);
  EXPECT_EQ(report.period.count + 1, report.ticks);
  EXPECT_FALSE(report.realtime.fifo);  // not asked for
  const std::string summary = report.summary();
  for (const char* part : {"period", "p99.9", "wake-up latency", "deadline misses", "dropped", "fallback events"})
    EXPECT_NE(summary.find(part), std::string::npos) << part;

  std::ifstream log(options.log_path);
  std::string line;
  std::getline(log, line);
  EXPECT_EQ(line, "# test session");
  std::getline(log, line);
  EXPECT_EQ(line, "# second line");
  std::getline(log, line);
  EXPECT_EQ(line, rt_log_header());
  int rows = 0, fallback_rows = 0, free_rows = 0;
  double last_t = -1.0;
  while (std::getline(log, line)) {
    ++rows;
    EXPECT_EQ(count_columns(line), count_columns(rt_log_header()));
    const double t = std::stod(line);
    EXPECT_GT(t, last_t);
    last_t = t;
    if (line.find(",FREE,") != std::string::npos) ++free_rows;
    std::stringstream cells(line);
    std::string cell;
    for (int i = 0; i < 9; ++i) std::getline(cells, cell, ',');
    if (cell == "1") ++fallback_rows;
  }
  EXPECT_EQ(static_cast<std::uint64_t>(rows), report.log_records);
  EXPECT_GT(free_rows, 0);
  EXPECT_GT(fallback_rows, 10);
  std::remove(options.log_path.c_str());
}

/// A plant whose end of period stalls once, at tick `at`, for stall_ms.
class StallingPlant final : public RtPlant {
 public:
  StallingPlant(int at, int stall_ms) : backend_(SimBackendConfig{}), at_(at), stall_ms_(stall_ms) {}
  std::string name() const override { return "stalling sim"; }
  JointBackend& backend() noexcept override { return backend_; }
  void after_tick() noexcept override {
    if (++ticks_ == at_) std::this_thread::sleep_for(std::chrono::milliseconds(stall_ms_));
  }

 private:
  SimBackend backend_;
  int at_, stall_ms_, ticks_ = 0;
};

TEST(RtSession, ADeadlineMissSkipsThePastDeadlinesAndTheSupervisorSeesIt) {
  StallingPlant plant(100, 4);
  Supervisor supervisor(plant.backend(), ApolloModel{}, tolerant());
  const RtReport report = run_session(plant, supervisor, SessionScript::hold(), quiet(0.4));
  EXPECT_EQ(report.exit_code, 0) << report.summary();
  EXPECT_GE(report.deadline_misses, 1u);
  EXPECT_GE(report.skipped_deadlines, 3u);
  EXPECT_GE(report.supervisor_overruns, 1u);
  EXPECT_GE(report.compute.max_ns, 4e6);
  EXPECT_EQ(report.ticks + report.skipped_deadlines, 400u);
}

TEST(RtSession, ALateTickIsTheSupervisorsWatchdogFault) {
  StallingPlant plant(100, 10);  // 10 periods: beyond max_tick_interval_periods = 3
  Supervisor supervisor(plant.backend(), ApolloModel{}, ControllerConfig{});
  const RtReport report = run_session(plant, supervisor, SessionScript::hold(), quiet(0.3));
  EXPECT_EQ(report.fault, FaultCause::kWatchdog) << report.summary();
  EXPECT_EQ(report.final_mode, Mode::kFault);
  EXPECT_EQ(report.exit_code, 3);
  EXPECT_NE(report.summary().find("fault watchdog"), std::string::npos);
}

TEST(RtSession, RequiredRealTimeThatCannotBeGrantedRefusesToRun) {
  std::unique_ptr<RtPlant> plant = make_plant("sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  RtRunnerOptions options = quiet(0.1);
  options.realtime.enabled = true;
  options.realtime.lock_memory = false;
  options.realtime.cpu = 1000;  // no such CPU: never granted
  options.require_realtime = true;
  const RtReport report = run_session(*plant, supervisor, SessionScript::hold(), options);
  EXPECT_EQ(report.exit_code, 4);
  EXPECT_EQ(report.ticks, 0u);
  EXPECT_FALSE(report.realtime.warnings.empty());
  EXPECT_NE(report.summary().find("not granted"), std::string::npos);
  EXPECT_EQ(supervisor.mode(), Mode::kDisabled);
}

TEST(RtSession, BadOptionsAndAnUnwritableLogAreReported) {
  std::unique_ptr<RtPlant> plant = make_plant("sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  EXPECT_THROW(run_session(*plant, supervisor, SessionScript::hold(), quiet(0.0)), ConfigError);
  RtRunnerOptions options = quiet(0.1);
  options.log_ring_capacity = 1000;  // not a power of two
  EXPECT_THROW(run_session(*plant, supervisor, SessionScript::hold(), options), ConfigError);
  options = quiet(0.1);
  options.log_path = "/nonexistent-dir/log.csv";
  const RtReport report = run_session(*plant, supervisor, SessionScript::hold(), options);
  EXPECT_EQ(report.exit_code, 6);
  EXPECT_NE(report.error.find("/nonexistent-dir/log.csv"), std::string::npos);
}

TEST(RtSession, TheCia402StackOnItsSimulatedRigRunsASession) {
  std::unique_ptr<RtPlant> plant = make_plant("cia402-sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  const RtReport report = run_session(*plant, supervisor, SessionScript::demo(0.6), quiet(0.6));
  EXPECT_EQ(report.exit_code, 0) << report.summary();
  EXPECT_EQ(report.fault, FaultCause::kNone);
  ASSERT_NE(plant->simulation(), nullptr);
  EXPECT_GT(report.mode_changes, 0u);
}

}  // namespace
}  // namespace freewrist
