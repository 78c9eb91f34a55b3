// The supervisor: modes and transitions, the paper's LOCKED and FREE
// behaviours on the simulated arm, latched faults, and a torque that is
// always finite and within limits whatever the inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <ostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <utility>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/estimation/fixed_estimator.hpp"
#include "freewrist/hal/scripted_backend.hpp"
#include "freewrist/sim/sim_session.hpp"

namespace freewrist {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

bool within_limits(const Eigen::Vector3d& tau, const ApolloModel& model) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(tau(i)) || std::abs(tau(i)) > model.joint_limits[i].torque_max_nm) return false;
  return true;
}

TEST(SupervisorModes, TransitionTable) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_EQ(sup.request_mode(Mode::kFree), CommandStatus::kRejectedDisabled);
  EXPECT_EQ(sup.set_wrist_goal(Eigen::Vector3d::Zero()), CommandStatus::kRejectedDisabled);
  EXPECT_EQ(sup.tick(0.001), TickStatus::kDisabled);
  EXPECT_EQ(backend.writes(), 0u);  // nothing is commanded when disabled

  EXPECT_EQ(sup.enable(0.002), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kLocked);
  EXPECT_FALSE(backend.brakes_engaged());
  // Preloaded with gravity: the first command is the gravity torque.
  Kinematics kin{ApolloModel{}};
  EXPECT_LT((backend.last_command().tau_active - kin.gravity_torque(backend.scripted_state.q_active)).norm(), 1e-12);

  for (Mode m : {Mode::kFree, Mode::kAdjustment, Mode::kLocked, Mode::kFree, Mode::kLocked})
    EXPECT_EQ(sup.request_mode(m), CommandStatus::kAccepted);
  EXPECT_EQ(sup.request_mode(Mode::kFault), CommandStatus::kRejectedInvalid);
  EXPECT_EQ(sup.request_mode(Mode::kDisabled), CommandStatus::kRejectedInvalid);
  EXPECT_EQ(sup.set_wrist_goal(Eigen::Vector3d::Zero()), CommandStatus::kRejectedInvalid);  // only in ADJUSTMENT
  sup.request_mode(Mode::kAdjustment);
  EXPECT_EQ(sup.set_wrist_goal(Eigen::Vector3d(kNaN, 0, 0)), CommandStatus::kRejectedInvalid);
  EXPECT_EQ(sup.disable(), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_TRUE(backend.brakes_engaged());
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kInactive);
}

TEST(SupervisorModes, EnableRefusesAJointReadingOutsideItsRange) {
  const ApolloModel model;
  const JointLimits& elbow = model.joint_limits[2];
  const JointLimits& wrist = model.joint_limits[4];
  const struct {
    int joint;
    double q;
    CommandStatus expected;
  } cases[] = {
      {0, 10.0, CommandStatus::kRejectedJointOutOfRange},  // an encoder a turn off
      {0, 1e308, CommandStatus::kRejectedJointOutOfRange},
      {0, -1e308, CommandStatus::kRejectedJointOutOfRange},
      {2, elbow.position_max_rad + 2.0 * kJointRangeMarginRad, CommandStatus::kRejectedJointOutOfRange},
      {2, elbow.position_min_rad - 2.0 * kJointRangeMarginRad, CommandStatus::kRejectedJointOutOfRange},
      {4, wrist.position_max_rad + 2.0 * kJointRangeMarginRad, CommandStatus::kRejectedJointOutOfRange},
      {2, elbow.position_max_rad + 0.5 * kJointRangeMarginRad, CommandStatus::kAccepted},  // resting on its stop
      {4, wrist.position_min_rad - 0.5 * kJointRangeMarginRad, CommandStatus::kAccepted},
  };
  for (const auto& c : cases) {
    ScriptedBackend backend;
    if (c.joint < kNumActiveJoints)
      backend.scripted_state.q_active(c.joint) = c.q;
    else
      backend.scripted_state.q_passive(c.joint - kNumActiveJoints) = c.q;
    Supervisor sup(backend, model, ControllerConfig{});
    EXPECT_EQ(sup.enable(0.001), c.expected) << "joint " << c.joint << " at " << c.q;
    if (c.expected == CommandStatus::kAccepted) {
      EXPECT_EQ(sup.mode(), Mode::kLocked);
      continue;
    }
    EXPECT_EQ(sup.mode(), Mode::kDisabled);
    EXPECT_TRUE(backend.brakes_engaged());
    EXPECT_EQ(backend.writes(), 0u);  // no torque, not even the preload
    EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kInactive);
    EXPECT_EQ(sup.tick(0.002), TickStatus::kDisabled);
  }
  EXPECT_STREQ(to_string(CommandStatus::kRejectedJointOutOfRange), "rejected_joint_out_of_range");
}

struct FaultCase {
  const char* name;
  void (*inject)(ScriptedBackend&);
  FaultCause expected;
  bool inject_keeps_failing_reads = false;
};

void PrintTo(const FaultCase& c, std::ostream* os) { *os << c.name; }

class SupervisorFaults : public ::testing::TestWithParam<FaultCase> {};

TEST_P(SupervisorFaults, LatchSafeOutputAndExplicitRecover) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(sup.enable(0.0), CommandStatus::kAccepted);
  for (int k = 1; k <= 5; ++k) ASSERT_NE(sup.tick(k * 1e-3), TickStatus::kFault);
  GetParam().inject(backend);
  EXPECT_EQ(sup.tick(6e-3), TickStatus::kFault);
  EXPECT_EQ(sup.mode(), Mode::kFault);
  EXPECT_EQ(sup.fault_cause(), GetParam().expected);
  // The safe output within the same tick: brakes on; until they report
  // engaged the motors hold the arm (gravity), then zero torque.
  EXPECT_TRUE(backend.brakes_engaged());
  Kinematics kin{ApolloModel{}};
  const Eigen::Vector3d hold = kin.gravity_torque(NominalPose::active_joints_rad());
  EXPECT_TRUE(sup.last_tick().tau_command.isZero() || (sup.last_tick().tau_command - hold).norm() < 0.05);
  if (backend.lifecycle_state() != LifecycleState::kActive) {
    EXPECT_TRUE(sup.last_tick().tau_command.isZero());
  }
  if (!GetParam().inject_keeps_failing_reads) {
    EXPECT_EQ(sup.tick(6.5e-3), TickStatus::kFault);
    EXPECT_EQ(sup.last_tick().tau_command, Eigen::Vector3d::Zero());
    if (backend.lifecycle_state() == LifecycleState::kActive) {
      EXPECT_EQ(backend.last_command().tau_active, Eigen::Vector3d::Zero());
    }
  }
  // Latched: the cause goes away, the fault stays; requests are refused.
  backend.heal();
  for (int k = 7; k < 20; ++k) EXPECT_EQ(sup.tick(k * 1e-3), TickStatus::kFault);
  EXPECT_EQ(sup.request_mode(Mode::kLocked), CommandStatus::kRejectedInFault);
  EXPECT_EQ(sup.enable(0.02), CommandStatus::kRejectedInFault);
  // Recover re-checks, then DISABLED; enable again to move.
  EXPECT_EQ(sup.recover(0.021), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_EQ(sup.fault_cause(), FaultCause::kNone);
  EXPECT_EQ(sup.enable(0.022), CommandStatus::kAccepted);
  EXPECT_EQ(sup.tick(0.023), TickStatus::kOk);
}

INSTANTIATE_TEST_SUITE_P(
    EveryCause, SupervisorFaults,
    ::testing::Values(
        FaultCase{"read_error", [](ScriptedBackend& b) { b.fail_reads = true; }, FaultCause::kBackendReadError, true},
        FaultCase{"write_error", [](ScriptedBackend& b) { b.fail_writes = true; }, FaultCause::kBackendWriteError},
        FaultCase{"nan_position", [](ScriptedBackend& b) { b.scripted_state.q_active(1) = kNaN; }, FaultCause::kNonFiniteState},
        FaultCase{"inf_passive", [](ScriptedBackend& b) { b.scripted_state.q_passive(2) = kInf; }, FaultCause::kNonFiniteState},
        FaultCase{"nan_torque", [](ScriptedBackend& b) { b.scripted_state.tau_active(0) = kNaN; }, FaultCause::kNonFiniteState},
        FaultCase{"encoder_jump", [](ScriptedBackend& b) { b.scripted_state.q_active(2) += 0.05; },
                  FaultCause::kEncoderJump},
        FaultCase{"wrist_encoder_jump", [](ScriptedBackend& b) { b.scripted_state.q_passive(0) += 0.1; },
                  FaultCause::kEncoderJump}),
    [](const ::testing::TestParamInfo<FaultCase>& param_info) { return std::string(param_info.param.name); });

TEST(SupervisorFaultsClock, TimeGoingBackwardsLatches) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  sup.enable(0.0);
  sup.tick(0.001);
  EXPECT_EQ(sup.tick(0.001), TickStatus::kFault);
  EXPECT_EQ(sup.fault_cause(), FaultCause::kClockNotMonotonic);
}

TEST(SupervisorFaultsRecover, RecoverFailsWhileTheStateIsStillBad) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  sup.enable(0.0);
  backend.scripted_state.q_active(0) = kNaN;
  sup.tick(0.001);
  ASSERT_EQ(sup.mode(), Mode::kFault);
  EXPECT_EQ(sup.recover(0.002), CommandStatus::kBackendError);
  EXPECT_EQ(sup.mode(), Mode::kFault);
}

TEST(SupervisorFaultsRecover, RecoverAlsoBringsBackABackendThatFailedWhileDisabled) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(backend.configure(), HalStatus::kOk);
  backend.fail_reads = true;
  JointState state;
  EXPECT_EQ(backend.read(0.0, state), HalStatus::kError);  // a read between sessions fails
  ASSERT_EQ(backend.lifecycle_state(), LifecycleState::kError);
  backend.fail_reads = false;
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_EQ(sup.enable(0.001), CommandStatus::kBackendError);  // not until recovered
  EXPECT_EQ(sup.recover(0.002), CommandStatus::kAccepted);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kInactive);
  EXPECT_EQ(sup.enable(0.003), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kLocked);
}

TEST(SupervisorHostileInputs, TorqueAlwaysFiniteAndWithinLimits) {
  // Random hostile joint readings (huge, tiny, alternating): the command is
  // always finite and within the motor limits, or the supervisor faults.
  const ApolloModel model;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> exponent(-300, 300), unit(-1, 1);
  int faults = 0;
  for (int trial = 0; trial < 200; ++trial) {
    ScriptedBackend backend;
    Supervisor sup(backend, model, ControllerConfig{});
    sup.enable(0.0);
    sup.request_mode(trial % 3 == 0 ? Mode::kFree : (trial % 3 == 1 ? Mode::kLocked : Mode::kAdjustment));
    if (sup.mode() == Mode::kAdjustment) sup.set_wrist_goal(Eigen::Vector3d::Constant(1e300));
    for (int k = 1; k <= 50; ++k) {
      for (int i = 0; i < 3; ++i) backend.scripted_state.q_active(i) = unit(rng) * std::pow(10.0, exponent(rng) / 100.0);
      sup.tick(k * 1e-3);
      EXPECT_TRUE(within_limits(sup.last_tick().tau_command, model));
      EXPECT_TRUE(within_limits(backend.last_command().tau_active, model));
    }
    if (sup.mode() == Mode::kFault) {
      ++faults;
      // Wild readings are glitches: each fault has its named cause.
      EXPECT_TRUE(sup.fault_cause() == FaultCause::kEncoderJump || sup.fault_cause() == FaultCause::kVelocityLimit ||
                  sup.fault_cause() == FaultCause::kFollowingError)
          << to_string(sup.fault_cause());
    }
  }
  EXPECT_GT(faults, 0);
}

// ---- the paper's behaviours on the simulated arm ------------------------------------------

class SupervisorOnSim : public ::testing::Test {
 protected:
  SimSession session{SimBackendConfig{}, ApolloModel{}, ControllerConfig{}};
  void SetUp() override { ASSERT_EQ(session.enable(), CommandStatus::kAccepted); }
  static double max_deviation(const Trajectory& tr, const Eigen::Vector3d& from) {
    return (tr.O_W_true.rowwise() - from.transpose()).rowwise().norm().maxCoeff();
  }
};

TEST_F(SupervisorOnSim, LockedHoldsItsSetpoint) {
  const Eigen::Vector3d W0 = session.backend().true_wrist_position();
  const Trajectory tr = session.run(3000);
  EXPECT_LT(max_deviation(tr, W0), 1e-5);
  EXPECT_TRUE((tr.mode.array() == static_cast<int>(Mode::kLocked)).all());
}

TEST_F(SupervisorOnSim, LockedResistsA5NPushSoftlyAndIntegralRemovesStaticError) {
  const Eigen::Vector3d W_set = session.supervisor().last_tick().O_W_setpoint;
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  const Trajectory tr = session.run(8000, push);
  const Eigen::VectorXd error = (tr.O_W_true.rowwise() - W_set.transpose()).rowwise().norm();
  // Soft: the push moves W by millimetres (k_p = 300 N/m: ~17 mm without integral).
  EXPECT_GT(error.maxCoeff(), 5e-3);
  EXPECT_LT(error.maxCoeff(), 20e-3);
  // While the push stays, the static error returns below 0.1 mm.
  EXPECT_LT(error.tail(1000).maxCoeff(), 1e-4);
  // Stable: no oscillation growing at the end.
  EXPECT_LT(tr.qd_filtered.bottomRows(1000).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_TRUE((tr.status.array() != static_cast<int>(TickStatus::kFault)).all());
}

TEST_F(SupervisorOnSim, FreeNeitherFallsNorDriftsAndYieldsToASmallPush) {
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Eigen::Vector3d W0 = session.backend().true_wrist_position();
  const Trajectory still = session.run(5000);
  EXPECT_LT(max_deviation(still, W0), 1e-3);  // < 1 mm over 5 s
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 2.0, 0.0;
  const Trajectory pushed = session.run(1000, push);
  const Eigen::Vector3d moved = session.backend().true_wrist_position() - W0;
  EXPECT_GT(moved.y(), 0.01);  // a 2 N push moves W by centimetres in a second
}

// FREE is only as good as the gravity model: an error below joint friction
// holds, a larger one drifts (why a real system identifies its payload).
double free_drift_with_payload_error(double factor) {
  SimBackendConfig plant;
  // The whole passive mass scaled (links 4-6 and the probe).
  plant.plant_model.probe.mass_kg *= factor;
  for (LinkInertia& link : plant.plant_model.wrist_links) link.mass_kg *= factor;
  SimSession mismatched(plant, ApolloModel{}, ControllerConfig{});
  EXPECT_EQ(mismatched.enable(), CommandStatus::kAccepted);
  mismatched.supervisor().request_mode(Mode::kFree);
  const Eigen::Vector3d W0 = mismatched.backend().true_wrist_position();
  mismatched.run(5000);
  return (mismatched.backend().true_wrist_position() - W0).norm();
}

TEST_F(SupervisorOnSim, FreeWithAModelErrorBelowFrictionDoesNotFall) {
  // 2 % of 0.6 kg at 0.19 m: 0.022 N m at the shoulder, under its 0.05 N m of friction.
  EXPECT_LT(free_drift_with_payload_error(1.02), 1e-3);
  // 20 %: 0.22 N m, more than friction holds.
  EXPECT_GT(free_drift_with_payload_error(1.20), 1e-2);
}

TEST_F(SupervisorOnSim, AdjustmentFollowsASmoothSetpointToItsGoal) {
  ASSERT_EQ(session.supervisor().request_mode(Mode::kAdjustment), CommandStatus::kAccepted);
  const Eigen::Vector3d W0 = session.backend().true_wrist_position();
  const Eigen::Vector3d goal = W0 + Eigen::Vector3d(0.0, 0.02, -0.01);
  ASSERT_EQ(session.supervisor().set_wrist_goal(goal), CommandStatus::kAccepted);
  const Trajectory tr = session.run(5000);
  EXPECT_EQ(session.supervisor().setpoint().position(), goal);  // the set-point lands exactly
  // W follows within the stick band of joint friction, which the slow integral works off.
  EXPECT_LT((session.backend().true_wrist_position() - goal).norm(), 0.5e-3);
  // The set-point never jumps: speed bounded by the configured limit.
  const double dt = session.period_s();
  double max_speed = 0;
  for (Eigen::Index k = 1; k < tr.size(); ++k)
    max_speed = std::max(max_speed, (tr.O_W_setpoint.row(k) - tr.O_W_setpoint.row(k - 1)).norm() / dt);
  EXPECT_LE(max_speed, ControllerConfig{}.adjustment.max_speed_m_s + 1e-9);
}

TEST_F(SupervisorOnSim, LockedCapturesWAndResetsTheIntegral) {
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  session.run(3000, push);
  EXPECT_GT(session.supervisor().impedance().integral().norm(), 0.0);
  session.supervisor().request_mode(Mode::kFree);
  session.run(100, push);
  const Eigen::Vector3d W_at_request = session.supervisor().last_tick().O_W;
  session.supervisor().request_mode(Mode::kLocked);
  EXPECT_EQ(session.supervisor().impedance().integral(), Eigen::Vector3d::Zero());
  session.run(1);
  EXPECT_EQ(session.supervisor().last_tick().O_W_setpoint, W_at_request);
}

}  // namespace
}  // namespace freewrist

namespace freewrist {
namespace {

TEST(SupervisorWatchdog, ALateTickOrTooManyOverrunsLatchAFault) {
  ScriptedBackend backend;
  Supervisor late(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(late.enable(0.0), CommandStatus::kAccepted);
  late.tick(0.001);
  late.tick(0.0039);  // 2.9 periods: still on time for the watchdog (an overrun, though)
  EXPECT_NE(late.mode(), Mode::kFault);
  EXPECT_EQ(late.overruns(), 1u);
  late.tick(0.0070);  // 3.1 periods after the previous tick: FAULT
  EXPECT_EQ(late.mode(), Mode::kFault);
  EXPECT_EQ(late.fault_cause(), FaultCause::kWatchdog);
  EXPECT_TRUE(backend.brakes_engaged());

  ScriptedBackend backend2;
  Supervisor jittery(backend2, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(jittery.enable(0.0), CommandStatus::kAccepted);
  double t = 0.0;
  for (int k = 0; k < 4; ++k) jittery.tick(t += 0.0016);  // 4 overruns in a row: tolerated
  jittery.tick(t += 0.001);                              // on time: the count restarts
  for (int k = 0; k < 4; ++k) jittery.tick(t += 0.0016);
  EXPECT_NE(jittery.mode(), Mode::kFault);
  jittery.tick(t += 0.0016);  // the 5th in a row
  EXPECT_EQ(jittery.fault_cause(), FaultCause::kWatchdog);
}

TEST(SupervisorEstimator, AStaleEstimatorMakesTargetingFallBackToTheFixedModel) {
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(sup.enable(0.0), CommandStatus::kAccepted);
  // An estimator that refuses any step over 0.2 mm per sample as a glitch.
  EstimatorLimits strict;
  strict.max_step_m = 2e-4;
  auto estimator = std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal(), 1e-4, strict);
  sup.attach_estimator(estimator);
  int k = 0;
  for (; k < 50; ++k) sup.tick((k + 1) * 1e-3);
  EXPECT_FALSE(sup.estimator_fallback());
  EXPECT_NEAR(sup.last_tick().I_J(0, 0), -0.3, 1e-12);
  // The arm moves 0.5 mm per 10 ms: every sample is rejected, the estimate is not kept up.
  for (int i = 0; i < 50; ++i, ++k) {
    backend.scripted_state.q_active(0) += 2.6e-4;  // W at 0.19 m from the axis: ~0.05 mm per tick
    sup.tick((k + 1) * 1e-3);
  }
  EXPECT_NE(sup.mode(), Mode::kFault);
  EXPECT_TRUE(sup.estimator_fallback());
  EXPECT_TRUE(sup.last_tick().estimator_fallback);
  EXPECT_NEAR(sup.last_tick().I_J(0, 0), ControllerConfig{}.targeting.fallback_J(0, 0), 1e-12);
  // Still again: samples are used (skipped as too small) and the estimator is back.
  for (int i = 0; i < 30; ++i, ++k) sup.tick((k + 1) * 1e-3);
  EXPECT_FALSE(sup.estimator_fallback());
  EXPECT_NEAR(sup.last_tick().I_J(0, 0), -0.3, 1e-12);
}

// The rule, at its boundary: the fallback starts when the last
// estimator_stale_periods calls all failed (REJECTED or REVERTED), not one
// later, and ends at the first call that does not fail, a SKIPPED one too.
class StalenessBoundary : public ::testing::TestWithParam<int> {};

TEST_P(StalenessBoundary, FallbackAfterExactlyStalePeriodsFailuresEndsAtTheFirstCallThatDoesNotFail) {
  const int stale_periods = GetParam();
  ControllerConfig config;
  config.targeting.estimator_stale_periods = stale_periods;
  config.targeting.estimator_decimation = 1;  // one estimator call per tick: the count is exact
  ScriptedBackend backend;
  Supervisor sup(backend, ApolloModel{}, config);
  ASSERT_EQ(sup.enable(0.0), CommandStatus::kAccepted);
  EstimatorLimits strict;
  strict.max_step_m = 2e-4;  // a step over 0.2 mm per call is REJECTED as a glitch
  auto estimator = std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal(), 1e-4, strict);
  sup.attach_estimator(estimator);
  double t = 0.0;
  const auto tick = [&] { sup.tick(t += 1e-3); };
  tick();  // primes the sequence
  ASSERT_EQ(estimator->health().last_status, EstimatorStatus::kPrimed);
  // Each tick W moves ~0.25 mm (0.0013 rad at 0.19 m): every call is REJECTED.
  for (int failures = 1; failures <= stale_periods; ++failures) {
    backend.scripted_state.q_active(0) += 1.3e-3;
    tick();
    ASSERT_EQ(estimator->health().last_status, EstimatorStatus::kRejected);
    EXPECT_EQ(sup.estimator_fallback(), failures >= stale_periods) << failures << " failures";
    EXPECT_EQ(sup.last_tick().estimator_fallback, failures >= stale_periods) << failures << " failures";
  }
  EXPECT_NEAR(sup.last_tick().I_J(0, 0), config.targeting.fallback_J(0, 0), 1e-12);
  ASSERT_NE(sup.mode(), Mode::kFault);
  // Still: the next call is SKIPPED (a step below r_eps), and that ends the fallback.
  tick();
  ASSERT_EQ(estimator->health().last_status, EstimatorStatus::kSkipped);
  EXPECT_FALSE(sup.estimator_fallback());
  EXPECT_FALSE(sup.last_tick().estimator_fallback);
  EXPECT_NEAR(sup.last_tick().I_J(0, 0), -0.3, 1e-12);
  // One failure short of the count again: no fallback.
  for (int failures = 1; failures < stale_periods; ++failures) {
    backend.scripted_state.q_active(0) += 1.3e-3;
    tick();
    EXPECT_FALSE(sup.estimator_fallback());
  }
}

INSTANTIATE_TEST_SUITE_P(Periods, StalenessBoundary, ::testing::Values(1, 2, 3, 7));

// A backend whose lifecycle hooks throw (a driver, a bus that fails by exception).
class ThrowingBackend final : public JointBackend {
 public:
  bool throw_on_configure = false;
  bool throw_on_activate = false;
  bool throw_on_deactivate = false;
  bool throw_on_recover = false;
  bool brakes = true;

 protected:
  bool on_configure() override {
    if (throw_on_configure) throw std::runtime_error("configure: no such device");
    return true;
  }
  bool on_activate() override {
    if (throw_on_activate) throw std::runtime_error("activate: bus off");
    return true;
  }
  bool on_deactivate() override {
    if (throw_on_deactivate) throw std::runtime_error("deactivate: bus off");
    return true;
  }
  bool on_recover() override {
    if (throw_on_recover) throw std::runtime_error("recover: bus off");
    return true;
  }
  void on_error() noexcept override { brakes = true; }
  bool do_read(double t_s, JointState& state) noexcept override {
    state = JointState{};
    state.stamp_s = t_s;
    state.q_active = NominalPose::active_joints_rad();
    state.q_passive = NominalPose::joints_rad().tail<3>();
    state.brakes_engaged = brakes;
    return true;
  }
  bool do_write(double, const JointCommand&) noexcept override { return true; }
  bool do_set_brakes(bool engaged) noexcept override {
    brakes = engaged;
    return true;
  }
};

TEST(SupervisorLifecycle, ABackendThatThrowsIsAStatusNeverAnException) {
  // Callable from a noexcept loop (Loop::run): the commands say so in their type.
  static_assert(noexcept(std::declval<Supervisor&>().enable(0.0)), "enable() must not throw");
  static_assert(noexcept(std::declval<Supervisor&>().disable()), "disable() must not throw");
  static_assert(noexcept(std::declval<Supervisor&>().recover(0.0)), "recover() must not throw");
  static_assert(noexcept(std::declval<Supervisor&>().request_mode(Mode::kLocked)), "request_mode() must not throw");
  static_assert(noexcept(std::declval<Supervisor&>().start_tip_move(std::declval<const TipMoveRequest&>())),
                "start_tip_move() must not throw");

  ThrowingBackend backend;
  Supervisor sup(backend, ApolloModel{}, ControllerConfig{});
  backend.throw_on_configure = true;
  EXPECT_EQ(sup.enable(0.0), CommandStatus::kBackendError);
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_TRUE(backend.brakes);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);  // a hook that throws has failed
  // Recovered (its own recover throwing first), it enables.
  backend.throw_on_configure = false;
  backend.throw_on_recover = true;
  EXPECT_EQ(sup.recover(0.001), CommandStatus::kBackendError);
  backend.throw_on_recover = false;
  EXPECT_EQ(sup.recover(0.002), CommandStatus::kAccepted);
  ASSERT_EQ(backend.lifecycle_state(), LifecycleState::kInactive);

  backend.throw_on_activate = true;
  EXPECT_EQ(sup.enable(0.003), CommandStatus::kBackendError);
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_TRUE(backend.brakes);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);
  backend.throw_on_activate = false;
  ASSERT_EQ(sup.recover(0.004), CommandStatus::kAccepted);
  ASSERT_EQ(sup.enable(0.005), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kLocked);
  EXPECT_FALSE(backend.brakes);

  // disable() with a deactivation that throws: brakes on, the backend in ERROR, DISABLED.
  backend.throw_on_deactivate = true;
  EXPECT_EQ(sup.disable(), CommandStatus::kAccepted);
  EXPECT_EQ(sup.mode(), Mode::kDisabled);
  EXPECT_TRUE(backend.brakes);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);
}

}  // namespace
}  // namespace freewrist
