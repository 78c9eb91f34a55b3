// The SafetyMonitor on its own: each check at its threshold (just inside,
// just beyond), as configured in ControllerConfig.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "freewrist/control/safety_monitor.hpp"
#include "freewrist/control/tick_record.hpp"

namespace freewrist {
namespace {

JointState nominal_state() {
  JointState s;
  s.q_active = NominalPose::active_joints_rad();
  s.q_passive = NominalPose::joints_rad().tail<3>();
  return s;
}

TEST(SafetyMonitor, WatchdogClockAndOverruns) {
  ControllerConfig config;
  SafetyMonitor m(ApolloModel{}, config);
  m.start(nominal_state());
  const double P = config.period_s;
  EXPECT_EQ(m.check_timing(1.0, P), FaultCause::kNone);
  EXPECT_EQ(m.check_timing(1.0, 0.0), FaultCause::kClockNotMonotonic);
  EXPECT_EQ(m.check_timing(std::numeric_limits<double>::quiet_NaN(), P), FaultCause::kClockNotMonotonic);
  EXPECT_EQ(m.check_timing(1.0, 2.99 * P), FaultCause::kNone);  // late, not too late: an overrun
  EXPECT_EQ(m.check_timing(1.0, 3.01 * P), FaultCause::kWatchdog);
  m.start(nominal_state());  // the run of overruns starts again
  const std::uint64_t before = m.overruns();
  for (int k = 1; k < config.watchdog.max_consecutive_overruns; ++k)
    EXPECT_EQ(m.check_timing(1.0, 1.6 * P), FaultCause::kNone) << k;
  EXPECT_EQ(m.check_timing(1.0, 1.6 * P), FaultCause::kWatchdog);
  EXPECT_EQ(m.overruns() - before, static_cast<std::uint64_t>(config.watchdog.max_consecutive_overruns));
  EXPECT_EQ(m.check_timing(1.0, 1.4 * P), FaultCause::kNone);  // within tolerance: not an overrun
}

TEST(SafetyMonitor, EncoderJumpAtVmaxDtPlusTheMargin) {
  ControllerConfig config;
  const ApolloModel model;
  SafetyMonitor m(model, config);
  const JointState trusted = nominal_state();
  m.start(trusted);
  const double dt = config.period_s;
  for (int j = 0; j < kNumJoints; ++j) {
    const double bound = model.joint_limits[j].velocity_max_rad_s * dt + config.monitor.encoder_jump_margin_rad;
    JointState s = trusted;
    double& q = j < kNumActiveJoints ? s.q_active(j) : s.q_passive(j - kNumActiveJoints);
    q += 0.999 * bound;
    EXPECT_EQ(m.check_reading(s, dt), FaultCause::kNone) << j;
    q += 0.002 * bound;
    EXPECT_EQ(m.check_reading(s, dt), FaultCause::kEncoderJump) << j;
    q = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(m.check_reading(s, dt), FaultCause::kEncoderJump) << j;
  }
  // Measured from the last trusted reading.
  JointState moved = trusted;
  moved.q_active(0) += 0.004;
  m.trust(moved);
  moved.q_active(0) += 0.004;
  EXPECT_EQ(m.check_reading(moved, dt), FaultCause::kNone);
}

TEST(SafetyMonitor, VelocityLimitAndMismatchCount) {
  ControllerConfig config;
  const ApolloModel model;
  SafetyMonitor m(model, config);
  m.start(nominal_state());
  const double dt = config.period_s;
  const double v_max = model.joint_limits[1].velocity_max_rad_s;
  Eigen::Vector3d qd(0.0, 0.99 * v_max, 0.0);
  // The drive agrees (its filter settles on the same value): no fault.
  for (int k = 0; k < 200; ++k) ASSERT_EQ(m.check_velocities(qd, qd, dt), FaultCause::kNone) << k;
  qd(1) = 1.01 * v_max;
  EXPECT_EQ(m.check_velocities(qd, qd, dt), FaultCause::kVelocityLimit);
  // A stuck position signal: the readings say still, the drive says moving.
  m.start(nominal_state());
  const Eigen::Vector3d still = Eigen::Vector3d::Zero();
  const Eigen::Vector3d drive(0.0, 1.0, 0.0);
  int ticks = 0;
  FaultCause cause = FaultCause::kNone;
  while (cause == FaultCause::kNone && ticks < 1000) {
    cause = m.check_velocities(still, drive, dt);
    ++ticks;
  }
  EXPECT_EQ(cause, FaultCause::kEncoderMismatch);
  // The filtered drive velocity crosses 0.2 rad/s at tick to_cross; the
  // disagreement latches when it has lasted more than velocity_mismatch_ticks.
  const int to_cross = static_cast<int>(std::ceil(std::log(1.0 - 0.2) / -(2.0 * M_PI * 50.0 * dt)));
  EXPECT_EQ(ticks, to_cross + config.monitor.velocity_mismatch_ticks);
  // Disabled by a zero limit.
  config.monitor.velocity_mismatch_limit_rad_s = 0.0;
  SafetyMonitor off(model, config);
  off.start(nominal_state());
  for (int k = 0; k < 1000; ++k) ASSERT_EQ(off.check_velocities(still, drive, dt), FaultCause::kNone);
}

TEST(SafetyMonitor, FollowingErrorAndTheBrakeWait) {
  ControllerConfig config;
  SafetyMonitor m(ApolloModel{}, config);
  const double limit = config.monitor.following_error_limit_m;
  const Eigen::Vector3d W(0.3, 0.0, -0.2);
  EXPECT_EQ(m.check_following(W + Eigen::Vector3d(0.999 * limit, 0, 0), W), FaultCause::kNone);
  EXPECT_EQ(m.check_following(W + Eigen::Vector3d(0, 1.001 * limit, 0), W), FaultCause::kFollowingError);
  EXPECT_EQ(m.check_following(Eigen::Vector3d::Constant(std::nan("")), W), FaultCause::kFollowingError);

  EXPECT_FALSE(m.brakes_must_be_held(true));
  for (int k = 1; k <= config.monitor.brake_engage_timeout_ticks; ++k) {
    EXPECT_TRUE(m.brakes_must_be_held(false));
    EXPECT_FALSE(m.brake_failure()) << k;
  }
  EXPECT_TRUE(m.brakes_must_be_held(false));
  EXPECT_TRUE(m.brake_failure());
  m.clear_brake_failure();
  EXPECT_FALSE(m.brake_failure());
  // Holding: gravity, and damping only on a fresh reading.
  const Eigen::Vector3d g(1.0, 3.8, -0.5), qd(0.1, -0.2, 0.3);
  EXPECT_EQ(m.hold_torque(g, qd, false), g);
  EXPECT_LT((m.hold_torque(g, qd, true) - (g - config.monitor.brake_wait_damping_nm_s_rad * qd)).norm(), 1e-15);
}

TEST(SupervisorNames, EveryValueHasItsNameAndPythonSpelling) {
  EXPECT_STREQ(to_string(FaultCause::kEncoderMismatch), "encoder_mismatch");
  EXPECT_STREQ(to_string(Mode::kAdjustment), "ADJUSTMENT");
  EXPECT_STREQ(to_string(CommandStatus::kRejectedStepTooLarge), "rejected_step_too_large");
  EXPECT_STREQ(to_string(TickStatus::kLimited), "limited");
  EXPECT_STREQ(to_string(MoveOutcome::kIllConditioned), "ill_conditioned");
  EXPECT_STREQ(to_string(static_cast<FaultCause>(99)), "unknown");
}

}  // namespace
}  // namespace freewrist
