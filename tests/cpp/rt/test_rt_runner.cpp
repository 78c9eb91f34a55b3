// The real-time runner's parts, and short real sessions on the scripted
// backend: histograms, the log format, the script, deadline misses and the
// skipping policy, the supervisor's watchdog given real time, the loop and
// the log writer on their two threads. Links freewrist::core and
// freewrist::rt only (the runner needs nothing else); CI runs it under
// ThreadSanitizer. No test asserts a timing: sessions run without
// SCHED_FIFO and with a watchdog that tolerates a stalled machine, except
// where a stall is made on purpose. Sessions on freewrist-rt's simulated
// plants are in tests/cpp/test_rt_plants.cpp.
#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "freewrist/hal/scripted_backend.hpp"
#include "freewrist/rt/latency_histogram.hpp"
#include "freewrist/rt/rt_log.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "rt_test_support.hpp"

namespace freewrist {
namespace {

using namespace rt_test;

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

TEST(LatencySummary, StoredDurationsAreSummarisedExactly) {
  Eigen::VectorXd d(1000);
  for (int i = 0; i < 1000; ++i) d(i) = 1000.0 - i;  // 1000 .. 1 ns, unsorted on purpose
  const LatencySummary s = summarize_durations(d);
  EXPECT_EQ(s.count, 1000u);
  EXPECT_DOUBLE_EQ(s.min_ns, 1.0);
  EXPECT_DOUBLE_EQ(s.p50_ns, 500.5);  // numpy.percentile(1..1000, 50)
  EXPECT_NEAR(s.p99_ns, 990.01, 1e-9);
  EXPECT_NEAR(s.p999_ns, 999.001, 1e-9);
  EXPECT_DOUBLE_EQ(s.max_ns, 1000.0);
  EXPECT_DOUBLE_EQ(s.mean_ns, 500.5);
  EXPECT_EQ(summarize_durations(Eigen::VectorXd(0)).count, 0u);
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

// ---------------------------------------------------------------- sessions

/// The scripted backend, its end of period stalling once, at tick `at`, for stall_ms.
class StallingPlant final : public RtPlant {
 public:
  StallingPlant(int at, int stall_ms) : at_(at), stall_ms_(stall_ms) {}
  std::string name() const override { return "stalling scripted"; }
  JointBackend& backend() noexcept override { return backend_; }
  void after_tick() noexcept override {
    if (++ticks_ == at_ && stall_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(stall_ms_));
  }

 private:
  ScriptedBackend backend_;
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
  StallingPlant plant(-1, 0);
  Supervisor supervisor(plant.backend(), ApolloModel{}, tolerant());
  RtRunnerOptions options = quiet(0.1);
  options.realtime.enabled = true;
  options.realtime.lock_memory = false;
  options.realtime.cpu = 1000;  // no such CPU: never granted
  options.require_realtime = true;
  const RtReport report = run_session(plant, supervisor, SessionScript::hold(), options);
  EXPECT_EQ(report.exit_code, 4);
  EXPECT_EQ(report.ticks, 0u);
  EXPECT_FALSE(report.realtime.warnings.empty());
  EXPECT_NE(report.summary().find("not granted"), std::string::npos);
  EXPECT_EQ(supervisor.mode(), Mode::kDisabled);
}

TEST(RtSession, BadOptionsAndAnUnwritableLogAreReported) {
  StallingPlant plant(-1, 0);
  Supervisor supervisor(plant.backend(), ApolloModel{}, tolerant());
  EXPECT_THROW(run_session(plant, supervisor, SessionScript::hold(), quiet(0.0)), ConfigError);
  RtRunnerOptions options = quiet(0.1);
  options.log_ring_capacity = 1000;  // not a power of two
  EXPECT_THROW(run_session(plant, supervisor, SessionScript::hold(), options), ConfigError);
  options = quiet(0.1);
  options.log_path = "/nonexistent-dir/log.csv";
  const RtReport report = run_session(plant, supervisor, SessionScript::hold(), options);
  EXPECT_EQ(report.exit_code, 6);
  EXPECT_NE(report.error.find("/nonexistent-dir/log.csv"), std::string::npos);
}

TEST(RtSession, EveryWriteOfTheLogIsCheckedAndTheOptionsAreBounded) {
  StallingPlant plant(-1, 0);
  Supervisor supervisor(plant.backend(), ApolloModel{}, tolerant());
  RtRunnerOptions options = quiet(0.05);
  options.log_path = "/dev/full";  // opens, and every write fails: No space left on device
  const RtReport full = run_session(plant, supervisor, SessionScript::hold(), options);
  EXPECT_EQ(full.exit_code, kRtExitLogFailed);
  EXPECT_NE((full.error + full.log_error).find("/dev/full"), std::string::npos);
  for (const std::size_t ring : {std::size_t{0}, std::size_t{1}, kMaxLogRingCapacity * 2, std::size_t{1} << 40}) {
    options = quiet(0.05);
    options.log_ring_capacity = ring;
    EXPECT_THROW(run_session(plant, supervisor, SessionScript::hold(), options), ConfigError) << ring;
  }
  options = quiet(kMaxSessionDurationS * 2);
  EXPECT_THROW(run_session(plant, supervisor, SessionScript::hold(), options), ConfigError);
  EXPECT_EQ(log_decimation_for(100.0, 1e-3), 10);
  EXPECT_EQ(log_decimation_for(1000.0, 1e-3), 1);
  EXPECT_EQ(log_decimation_for(0.01, 1e-3), 100000);
  for (const double bad : {1e-300, 0.0, -1.0, 1e6, std::nan(""), HUGE_VAL})
    EXPECT_THROW(log_decimation_for(bad, 1e-3, "--log-rate"), ConfigError) << bad;
}

TEST(RtSession, TheLoopAndTheLogWriterShareOnlyTheRingsAndTheReport) {
  // A demo session on the scripted backend (no hand, no push: the script says
  // so in its events), with a log at the full rate: the loop thread pushes
  // while this thread drains (ThreadSanitizer runs this executable in CI).
  StallingPlant plant(-1, 0);
  Supervisor supervisor(plant.backend(), ApolloModel{}, tolerant());
  RtRunnerOptions options = quiet(0.5);
  options.log_path = temp_path("freewrist_rt_threads.csv");
  options.log_decimation = 1;
  options.log_ring_capacity = 64;  // small: the writer must keep up or drop (counted)
  const RtReport report = run_session(plant, supervisor, SessionScript::demo(0.5), options);
  EXPECT_EQ(report.exit_code, 0) << report.summary();
  EXPECT_EQ(report.log_records + report.log_dropped, report.ticks);
  EXPECT_GE(report.mode_changes, 2u);  // FREE, then LOCKED
  std::ifstream log(options.log_path);
  std::string line;
  std::uint64_t rows = 0;
  while (std::getline(log, line))
    if (!line.empty() && line[0] != '#' && line.rfind("t,", 0) != 0) ++rows;
  EXPECT_EQ(rows, report.log_records);
  std::remove(options.log_path.c_str());
}

}  // namespace
}  // namespace freewrist
