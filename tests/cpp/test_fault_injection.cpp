// SimBackend's injected faults, each as the backend's output shows it.
#include <gtest/gtest.h>

#include <cmath>

#include "freewrist/control/flight_recorder.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {
namespace {

class Injected : public ::testing::Test {
 protected:
  SimBackend backend{SimBackendConfig{}};
  JointState state;
  void SetUp() override {
    backend.configure();
    backend.activate();
  }
  static InjectedFault fault(InjectedFaultType type, int joint, double t0, double t1 = 1e300, double magnitude = 0.0) {
    return InjectedFault{type, joint, t0, t1, magnitude};
  }
};

TEST_F(Injected, EncoderFaultsShowInTheReadingsOnlyWhileActive) {
  backend.inject(fault(InjectedFaultType::kEncoderDropout, 1, 0.010, 0.020));
  backend.inject(fault(InjectedFaultType::kEncoderJump, 3, 0.030, 0.040, 0.1));
  ASSERT_EQ(backend.read(0.005, state), HalStatus::kOk);
  const double q1 = state.q_active(1), q4 = state.q_passive(0);
  backend.read(0.015, state);
  EXPECT_EQ(state.q_active(1), 0.0);
  backend.read(0.025, state);
  EXPECT_NEAR(state.q_active(1), q1, 1e-4);
  backend.read(0.035, state);
  EXPECT_NEAR(state.q_passive(0) - q4, 0.1, 1e-3);
  backend.read(0.045, state);
  EXPECT_NEAR(state.q_passive(0), q4, 1e-3);
}

TEST_F(Injected, AStuckEncoderFreezesWhileTheDriveVelocityTellsTheTruth) {
  backend.set_brakes(false);
  backend.set_external_wrist_force(Eigen::Vector3d(0, 3.0, 0));  // the arm moves (joint 1 turns)
  backend.inject(fault(InjectedFaultType::kEncoderStuck, 0, 0.0));
  backend.read(0.0, state);
  const double frozen = state.q_active(0);
  for (int k = 1; k <= 200; ++k) backend.read(k * 1e-3, state);
  EXPECT_EQ(state.q_active(0), frozen);
  EXPECT_GT(std::abs(backend.true_q_active()(0) - frozen), 1e-3);
  EXPECT_GT(std::abs(state.qd_active(0)), 0.01);  // the drive's own velocity still moves
}

TEST_F(Injected, ReadWriteErrorsDeratingAndBrakeFailure) {
  backend.inject(fault(InjectedFaultType::kReadError, -1, 0.010, 0.011));
  EXPECT_EQ(backend.read(0.005, state), HalStatus::kOk);
  EXPECT_EQ(backend.read(0.0105, state), HalStatus::kError);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);
  EXPECT_TRUE(backend.brakes_engaged());
  ASSERT_EQ(backend.recover(), HalStatus::kOk);
  backend.activate();
  backend.clear_injected_faults();

  backend.inject(fault(InjectedFaultType::kWriteError, -1, 0.02, 0.03));
  JointCommand command;
  EXPECT_EQ(backend.write(0.015, command), HalStatus::kOk);
  EXPECT_EQ(backend.write(0.025, command), HalStatus::kError);
  backend.recover();
  backend.activate();
  backend.clear_injected_faults();

  backend.inject(fault(InjectedFaultType::kTorqueDerating, 1, 0.0, 1e300, 2.0));
  backend.set_brakes(false);
  command.tau_active << 0.0, 15.0, 0.0;
  backend.write(0.04, command);
  backend.read(0.041, state);
  EXPECT_DOUBLE_EQ(state.tau_active(1), 2.0);

  backend.inject(fault(InjectedFaultType::kBrakeFailure, -1, 0.0));
  EXPECT_EQ(backend.set_brakes(true), HalStatus::kOk);  // asked...
  backend.read(0.042, state);
  EXPECT_FALSE(state.brakes_engaged);  // ...but the feedback tells the truth
  backend.clear_injected_faults();
  backend.read(0.043, state);
  EXPECT_TRUE(state.brakes_engaged);  // once the failure is over, the brake engages
}

TEST(FlightRecorder, KeepsTheLastTicksInOrderAndFreezesOnce) {
  FlightRecorder recorder(4);
  TickRecord r;
  for (int k = 1; k <= 6; ++k) {
    r.t_s = k;
    recorder.push(r);
  }
  ASSERT_EQ(recorder.size(), 4u);
  EXPECT_DOUBLE_EQ(recorder.at(0).t_s, 3.0);
  EXPECT_DOUBLE_EQ(recorder.at(3).t_s, 6.0);
  recorder.freeze();
  ASSERT_EQ(recorder.dump_size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(recorder.dump_at(i).t_s, 3.0 + i);  // oldest first
  EXPECT_EQ(recorder.size(), 0u);  // the live ring starts again
  for (int k = 7; k <= 12; ++k) {
    r.t_s = k;
    recorder.push(r);
  }
  recorder.freeze();  // a second freeze keeps the first fault's context
  EXPECT_EQ(recorder.dump_size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(recorder.dump_at(i).t_s, 3.0 + i);
  ASSERT_EQ(recorder.size(), 4u);
  EXPECT_DOUBLE_EQ(recorder.at(0).t_s, 9.0);
  EXPECT_DOUBLE_EQ(recorder.at(3).t_s, 12.0);
  recorder.clear_dump();
  EXPECT_FALSE(recorder.has_dump());
  EXPECT_THROW(FlightRecorder(0), ConfigError);
}

TEST(FlightRecorder, ColumnsHoldEveryFieldOfEveryRecordOldestFirst) {
  FlightRecorder recorder(3);
  for (int k = 1; k <= 5; ++k) {
    TickRecord r;
    r.t_s = 0.001 * k;
    r.mode = k == 5 ? Mode::kFault : Mode::kLocked;
    r.fault = k == 5 ? FaultCause::kEncoderJump : FaultCause::kNone;
    r.status = TickStatus::kLimited;
    r.move = MoveOutcome::kActive;
    r.estimator_fallback = k % 2 == 0;
    r.brakes_engaged = false;
    r.brake_failure = k == 5;
    r.q_active = Eigen::Vector3d(k, 2 * k, 3 * k);
    r.qd_filtered = -r.q_active;
    r.q_passive = 0.5 * r.q_active;
    r.O_W = Eigen::Vector3d(0.1, 0.0, -k);
    r.O_T = 2.0 * r.O_W;
    r.O_W_setpoint = 3.0 * r.O_W;
    r.O_T_setpoint = 4.0 * r.O_W;
    r.O_force_at_W = Eigen::Vector3d::Constant(k);
    r.tau_requested = Eigen::Vector3d::Constant(-k);
    r.tau_command = Eigen::Vector3d::Constant(0.5 * k);
    r.I_J << 1, 2, 3, 4, 5, 6, 7, 8, k;
    recorder.push(r);
    if (k == 4) recorder.freeze();
  }
  // Frozen at k = 4: the dump holds ticks 2-4, the live ring tick 5 only.
  for (const bool dumped : {true, false}) {
    const TickRecords c = recorder.columns(dumped);
    const std::size_t n = dumped ? recorder.dump_size() : recorder.size();
    ASSERT_EQ(c.size(), static_cast<Eigen::Index>(n));
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      const TickRecord& r = dumped ? recorder.dump_at(static_cast<std::size_t>(i)) : recorder.at(static_cast<std::size_t>(i));
      EXPECT_DOUBLE_EQ(c.t_s(i), r.t_s);
      EXPECT_EQ(c.mode(i), static_cast<int>(r.mode));
      EXPECT_EQ(c.fault(i), static_cast<int>(r.fault));
      EXPECT_EQ(c.status(i), static_cast<int>(r.status));
      EXPECT_EQ(c.move(i), static_cast<int>(r.move));
      EXPECT_EQ(c.estimator_fallback(i), r.estimator_fallback ? 1 : 0);
      EXPECT_EQ(c.brakes_engaged(i), 0);
      EXPECT_EQ(c.brake_failure(i), r.brake_failure ? 1 : 0);
      EXPECT_EQ(Eigen::Vector3d(c.q_active.row(i)), r.q_active);
      EXPECT_EQ(Eigen::Vector3d(c.qd_filtered.row(i)), r.qd_filtered);
      EXPECT_EQ(Eigen::Vector3d(c.q_passive.row(i)), r.q_passive);
      EXPECT_EQ(Eigen::Vector3d(c.O_W.row(i)), r.O_W);
      EXPECT_EQ(Eigen::Vector3d(c.O_T.row(i)), r.O_T);
      EXPECT_EQ(Eigen::Vector3d(c.O_W_setpoint.row(i)), r.O_W_setpoint);
      EXPECT_EQ(Eigen::Vector3d(c.O_T_setpoint.row(i)), r.O_T_setpoint);
      EXPECT_EQ(Eigen::Vector3d(c.O_force_at_W.row(i)), r.O_force_at_W);
      EXPECT_EQ(Eigen::Vector3d(c.tau_requested.row(i)), r.tau_requested);
      EXPECT_EQ(Eigen::Vector3d(c.tau_command.row(i)), r.tau_command);
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) EXPECT_EQ(c.I_J(i, 3 * a + b), r.I_J(a, b));
    }
  }
  const TickRecords live = recorder.columns(false);
  ASSERT_EQ(live.size(), 1);
  EXPECT_DOUBLE_EQ(live.t_s(0), 0.005);
  EXPECT_EQ(live.brake_failure(0), 1);
  const TickRecords dump = recorder.columns(true);
  ASSERT_EQ(dump.size(), 3);
  EXPECT_DOUBLE_EQ(dump.t_s(0), 0.002);
  EXPECT_DOUBLE_EQ(dump.t_s(2), 0.004);
  EXPECT_EQ(dump.I_J(2, 8), 4.0);
  EXPECT_EQ(dump.estimator_fallback(0), 1);
  EXPECT_EQ(dump.q_active(1, 2), 9.0);
  recorder.clear_dump();
  EXPECT_EQ(recorder.columns(true).size(), 0);

  TickRecords shorter = dump;
  shorter.truncate(2);
  EXPECT_EQ(shorter.size(), 2);
  EXPECT_EQ(shorter.I_J.rows(), 2);
  EXPECT_EQ(shorter.tau_command.rows(), 2);
  EXPECT_EQ(shorter.brake_failure.size(), 2);
  EXPECT_DOUBLE_EQ(shorter.t_s(1), dump.t_s(1));
}

}  // namespace
}  // namespace freewrist
