// The pieces of a tick: velocity estimation, impedance with anti-windup,
// safety filter, smooth set-point.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "freewrist/control/laws.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(VelocityEstimator, ConvergesToTheTrueVelocityOfARamp) {
  VelocityEstimator estimator(1e-3, 50.0);
  const Eigen::Vector3d v(0.1, -0.2, 0.3);
  estimator.reset(Eigen::Vector3d::Zero());
  for (int k = 1; k <= 200; ++k) estimator.update(v * (k * 1e-3), 1e-3);
  EXPECT_LT((estimator.velocity() - v).norm(), 1e-9);
}

TEST(VelocityEstimator, LowPassAttenuatesQuantizationNoise) {
  VelocityEstimator estimator(1e-3, 20.0);
  estimator.reset(Eigen::Vector3d::Zero());
  double peak = 0.0;
  for (int k = 1; k <= 2000; ++k) {
    // An encoder flickering by one count (7.7 urad) around a fixed angle.
    const double q = (k % 2) * 7.67e-6;
    peak = std::max(peak, std::abs(estimator.update(Eigen::Vector3d::Constant(q), 1e-3)(0)));
  }
  const double raw = 7.67e-6 / 1e-3;
  EXPECT_LT(peak, 0.2 * raw);
}

TEST(VelocityEstimator, IgnoresNonFiniteAndNonPositiveDt) {
  VelocityEstimator estimator(1e-3, 50.0);
  estimator.reset(Eigen::Vector3d::Zero());
  estimator.update(Eigen::Vector3d::Constant(1e-3), 1e-3);
  const Eigen::Vector3d before = estimator.velocity();
  estimator.update(Eigen::Vector3d::Constant(kNaN), 1e-3);
  estimator.update(Eigen::Vector3d::Constant(2e-3), 0.0);
  estimator.update(Eigen::Vector3d::Constant(2e-3), -1e-3);
  EXPECT_EQ(estimator.velocity(), before);
  EXPECT_TRUE(estimator.velocity().allFinite());
}

TEST(WristImpedanceLaw, ProportionalIntegralDampingAndAntiWindup) {
  WristImpedanceGains gains;
  gains.stiffness_n_m = 300;
  gains.integral_gain_n_m_s = 600;
  gains.damping_n_s_m = 40;
  gains.integral_force_limit_n = 5;
  WristImpedanceLaw law(gains);
  const Eigen::Vector3d setpoint(0.01, 0, 0), W = Eigen::Vector3d::Zero(), v(0, 0.1, 0);
  const Eigen::Vector3d f = law.force(setpoint, Eigen::Vector3d::Zero(), W, v, 1e-3, true);
  // Damping acts on the velocity error: matching the set-point's velocity costs nothing.
  const Eigen::Vector3d f_moving = law.force(setpoint, v, W, v, 0.0, true);
  EXPECT_NEAR(f_moving(1), 0.0, 1e-12);
  EXPECT_NEAR(f(0), 300 * 0.01 + 600 * 0.01 * 1e-3, 1e-12);
  EXPECT_NEAR(f(1), -40 * 0.1, 1e-12);
  // A long constant error: the integral force saturates at its limit.
  for (int k = 0; k < 100000; ++k) law.force(setpoint, Eigen::Vector3d::Zero(), W, Eigen::Vector3d::Zero(), 1e-3, true);
  EXPECT_NEAR(gains.integral_gain_n_m_s * law.integral()(0), 5.0, 1e-12);
  // Frozen while saturated: integrate = false keeps it.
  const Eigen::Vector3d frozen = law.integral();
  law.force(-setpoint, Eigen::Vector3d::Zero(), W, Eigen::Vector3d::Zero(), 1e-3, false);
  EXPECT_EQ(law.integral(), frozen);
  law.reset();
  EXPECT_EQ(law.integral(), Eigen::Vector3d::Zero());
}

TEST(SafetyFilter, SaturatesRateLimitsAndZeroesNonFinite) {
  SafetyFilter filter(Eigen::Vector3d(10, 20, 10), Eigen::Vector3d::Constant(300));
  filter.reset(Eigen::Vector3d::Zero());
  Eigen::Vector3d out;
  // A step of 5 N m is rate-limited to 0.3 N m per millisecond.
  EXPECT_EQ(filter.filter(Eigen::Vector3d(5, 0, 0), 1e-3, out), SafetyFilterStatus::kLimited);
  EXPECT_NEAR(out(0), 0.3, 1e-12);
  EXPECT_TRUE(filter.limited_joints()(0));
  EXPECT_FALSE(filter.limited_joints()(1));
  // Ramp up far beyond the limit: the output stops at the saturation.
  for (int k = 0; k < 1000; ++k) filter.filter(Eigen::Vector3d(50, -50, 1e300), 1e-3, out);
  EXPECT_EQ(out, Eigen::Vector3d(10, -20, 10));
  // Non-finite in: zero out, and the status says so.
  EXPECT_EQ(filter.filter(Eigen::Vector3d(kNaN, 0, 0), 1e-3, out), SafetyFilterStatus::kNonFinite);
  EXPECT_EQ(out, Eigen::Vector3d::Zero());
  EXPECT_EQ(filter.filter(Eigen::Vector3d(0, std::numeric_limits<double>::infinity(), 0), 1e-3, out),
            SafetyFilterStatus::kNonFinite);
  EXPECT_EQ(out, Eigen::Vector3d::Zero());
  // Within limits and rate: passes through unchanged.
  EXPECT_EQ(filter.filter(Eigen::Vector3d(0.1, -0.1, 0.2), 1e-3, out), SafetyFilterStatus::kOk);
  EXPECT_EQ(out, Eigen::Vector3d(0.1, -0.1, 0.2));
}

TEST(SafetyFilter, RejectsBadLimitsAtConstruction) {
  EXPECT_THROW(SafetyFilter(Eigen::Vector3d(0, 1, 1), Eigen::Vector3d::Ones()), ConfigError);
  EXPECT_THROW(SafetyFilter(Eigen::Vector3d::Ones(), Eigen::Vector3d(1, kNaN, 1)), ConfigError);
}

TEST(SetpointGenerator, BoundedSpeedAndAccelerationNoOvershoot) {
  SetpointLimits limits;
  limits.max_speed_m_s = 0.02;
  limits.max_acceleration_m_s2 = 0.1;
  SetpointGenerator generator(limits);
  generator.reset(Eigen::Vector3d::Zero());
  const Eigen::Vector3d goal(0.03, -0.01, 0.005);
  ASSERT_TRUE(generator.set_goal(goal));
  const double dt = 1e-3;
  Eigen::Vector3d previous = generator.position(), previous_velocity = Eigen::Vector3d::Zero();
  double max_speed = 0, max_accel = 0, max_off_line = 0;
  int steps = 0;
  while (!generator.arrived() && steps < 10000) {
    const Eigen::Vector3d p = generator.step(dt);
    const Eigen::Vector3d v = (p - previous) / dt;
    max_speed = std::max(max_speed, v.norm());
    max_accel = std::max(max_accel, (v - previous_velocity).norm() / dt);
    // On the straight segment and never beyond the goal.
    const double along = p.dot(goal.normalized());
    EXPECT_LE(along, goal.norm() + 1e-8);
    max_off_line = std::max(max_off_line, (p - along * goal.normalized()).norm());
    previous = p;
    previous_velocity = v;
    ++steps;
  }
  EXPECT_TRUE(generator.arrived());
  EXPECT_EQ(generator.position(), goal);
  EXPECT_LE(max_speed, 0.02 + 1e-9);
  EXPECT_LE(max_accel, 0.1 + 1e-6);
  EXPECT_LT(max_off_line, 1e-12);
  EXPECT_GT(max_speed, 0.0199);  // and it does use the speed it is allowed
  // Time: distance / v_max plus the ramps, not much more.
  const double t = steps * dt, d = goal.norm();
  EXPECT_LT(t, d / 0.02 + 0.02 / 0.1 + 0.05);
  EXPECT_FALSE(generator.set_goal(Eigen::Vector3d(kNaN, 0, 0)));
  EXPECT_EQ(generator.goal(), goal);
}

TEST(ControllerConfig, DefaultsValidAndEveryBadFieldNamed) {
  EXPECT_NO_THROW(ControllerConfig{}.validate());
  const auto expect_named = [](auto mutate, const char* field) {
    ControllerConfig c;
    mutate(c);
    try {
      c.validate();
      ADD_FAILURE() << "accepted bad " << field;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expect_named([](ControllerConfig& c) { c.period_s = 0; }, "period_s");
  expect_named([](ControllerConfig& c) { c.impedance.stiffness_n_m = -1; }, "stiffness_n_m");
  expect_named([](ControllerConfig& c) { c.impedance.integral_gain_n_m_s = kNaN; }, "integral_gain_n_m_s");
  expect_named([](ControllerConfig& c) { c.impedance.damping_n_s_m = 0; }, "damping_n_s_m");
  expect_named([](ControllerConfig& c) { c.velocity_filter_cutoff_hz = 600; }, "velocity_filter_cutoff_hz");
  expect_named([](ControllerConfig& c) { c.torque_rate_limit_nm_s(1) = 0; }, "torque_rate_limit_nm_s");
  expect_named([](ControllerConfig& c) { c.torque_limit_scale = 1.5; }, "torque_limit_scale");
  expect_named([](ControllerConfig& c) { c.adjustment.max_speed_m_s = -1; }, "max_speed_m_s");
}

}  // namespace
}  // namespace freewrist
