// Sessions of the real-time runner on freewrist-rt's plants (apps/freewrist_rt/plant.hpp):
// the plant factory and its errors, a demo session on the simulated arm whose
// log is what replay reads and whose report carries the estimator's fallback,
// a tip move cut by the session's end (exit 7), and the CiA 402 stack on its
// simulated rig. No test asserts a timing.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/rt/rt_log.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "freewrist/sim/session_setup.hpp"
#include "plant.hpp"  // apps/freewrist_rt
#include "rt/rt_test_support.hpp"  // tolerant(), quiet(), temp_path()

namespace freewrist {
namespace {

using namespace rt_test;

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

TEST(RtSession, ATipMoveCutByTheSessionsEndIsExit7) {
  std::unique_ptr<RtPlant> plant = make_plant("sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  BroydenEstimator estimator(paper_initial_J());
  supervisor.attach_estimator(&estimator);
  // hold: the move starts at 50 % of 0.2 s; 20 mm cannot be done in 0.1 s.
  const SessionScript script = SessionScript::by_name("hold", 0.2, Eigen::Vector3d(0.0, 0.02, 0.0));
  const RtReport report = run_session(*plant, supervisor, script, quiet(0.2));
  ASSERT_TRUE(report.tip_move_requested);
  if (report.tip_move_status == CommandStatus::kAccepted) {
    EXPECT_EQ(report.tip_move_outcome, MoveOutcome::kActive) << report.summary();
    EXPECT_TRUE(report.tip_move_cut_by_end());
    EXPECT_EQ(report.exit_code, kRtExitMoveCut);
    EXPECT_NE(report.summary().find("CUT by the session's end"), std::string::npos);
  } else {
    EXPECT_NE(report.summary().find("tip move: refused"), std::string::npos);
  }
  EXPECT_STREQ(rt_exit_meaning(kRtExitMoveCut), "the session ended while the tip move was still under way");
}

TEST(RtSession, TheCia402StackOnItsSimulatedRigRunsASession) {
  std::unique_ptr<RtPlant> plant = make_plant("cia402-sim", SimBackendConfig{}, nullptr);
  Supervisor supervisor(plant->backend(), ApolloModel{}, tolerant());
  const RtReport report = run_session(*plant, supervisor, SessionScript::demo(0.6), quiet(0.6));
  EXPECT_EQ(report.exit_code, 0) << report.summary();
  EXPECT_EQ(report.fault, FaultCause::kNone);
  EXPECT_TRUE(plant->set_external_force(Eigen::Vector3d::Zero()));  // a simulated hand can push
  EXPECT_GT(report.mode_changes, 0u);
}

}  // namespace
}  // namespace freewrist
