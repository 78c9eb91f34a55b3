// The hardware lifecycle on the simulated backend, and its physics.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {
namespace {

TEST(SimBackendEdges, AReadFarAheadOrAtAnAbsurdTimeFailsAtOnce) {
  SimBackend backend{SimBackendConfig{}};
  backend.configure();
  backend.activate();
  JointState state;
  ASSERT_EQ(backend.read(0.0, state), HalStatus::kOk);
  EXPECT_NE(backend.read(1e16, state), HalStatus::kOk);  // would integrate 1e19 steps
  SimBackend far{SimBackendConfig{}};
  far.configure();
  far.activate();
  EXPECT_NE(far.read(-1e308, state), HalStatus::kOk);
  EXPECT_NE(far.read(2e9, state), HalStatus::kOk);
  SimBackend ok{SimBackendConfig{}};
  ok.configure();
  ok.activate();
  ASSERT_EQ(ok.read(0.0, state), HalStatus::kOk);
  ASSERT_EQ(ok.read(SimBackendConfig{}.max_read_interval_s, state), HalStatus::kOk);
  EXPECT_TRUE(state.q_active.allFinite());
  SimBackendConfig bad;
  bad.max_read_interval_s = 0.0;
  EXPECT_THROW(SimBackend{bad}, ConfigError);
}

TEST(SimBackendEdges, TheMotorisedJointsStopAtTheirLimits) {
  SimBackend backend{SimBackendConfig{}};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  JointState state;
  JointCommand command;
  command.tau_active << 0.0, -3.0, 0.0;
  double lowest = 1e9;
  double last = 0.0;
  for (int k = 0; k <= 500; ++k) {
    ASSERT_EQ(backend.read(k * 1e-3, state), HalStatus::kOk);
    ASSERT_EQ(backend.write(k * 1e-3, command), HalStatus::kOk);
    lowest = std::min(lowest, backend.true_q_active()(1));
    last = backend.true_q_active()(1);
  }
  EXPECT_NEAR(last, ApolloModel{}.joint_limits[1].position_min_rad, 2e-4);  // at rest on the stop
  const double limit = ApolloModel{}.joint_limits[1].position_min_rad;
  EXPECT_LT(lowest, limit + 0.05);  // it reached the stop (it went to -2.41 rad without one)
  EXPECT_GT(lowest, limit - 3e-3);  // the impact's overshoot into a 1e5 N m/rad stop
  EXPECT_GT(backend.joint_stop_hits(), 0u);
}

TEST(JointBackendLifecycle, ReadableWhenInactiveCommandableOnlyWhenActive) {
  SimBackend backend{SimBackendConfig{}};
  JointState state;
  JointCommand command;
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kUnconfigured);
  EXPECT_EQ(backend.read(0.0, state), HalStatus::kNotReady);
  EXPECT_EQ(backend.activate(), HalStatus::kNotReady);
  EXPECT_EQ(backend.configure(), HalStatus::kOk);
  EXPECT_EQ(backend.configure(), HalStatus::kNotReady);
  EXPECT_EQ(backend.read(0.0, state), HalStatus::kOk);
  EXPECT_EQ(state.sequence, 1u);
  EXPECT_EQ(backend.write(0.0, command), HalStatus::kNotReady);
  EXPECT_EQ(backend.set_brakes(false), HalStatus::kNotReady);  // cannot open the brakes when inactive
  EXPECT_EQ(backend.set_brakes(true), HalStatus::kOk);         // can always close them
  EXPECT_EQ(backend.activate(), HalStatus::kOk);
  EXPECT_EQ(backend.write(0.0, command), HalStatus::kOk);
  EXPECT_EQ(backend.set_brakes(false), HalStatus::kOk);
  EXPECT_FALSE(backend.brakes_engaged());
  EXPECT_EQ(backend.deactivate(), HalStatus::kOk);
  EXPECT_TRUE(backend.brakes_engaged());
  EXPECT_EQ(backend.write(0.0, command), HalStatus::kNotReady);
}

TEST(JointBackendLifecycle, ErrorIsSafeAndNeedsRecover) {
  SimBackend backend{SimBackendConfig{}};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  JointCommand command;
  command.tau_active << 1.0, 2.0, 3.0;
  backend.write(0.0, command);
  backend.signal_error();
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);
  EXPECT_TRUE(backend.brakes_engaged());
  JointState state;
  EXPECT_EQ(backend.read(0.001, state), HalStatus::kNotReady);
  EXPECT_EQ(backend.write(0.001, command), HalStatus::kNotReady);
  EXPECT_EQ(backend.activate(), HalStatus::kNotReady);
  EXPECT_EQ(backend.recover(), HalStatus::kOk);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kInactive);
  // A non-finite command is refused by the drive: ERROR.
  backend.activate();
  command.tau_active(0) = NAN;
  EXPECT_EQ(backend.write(0.002, command), HalStatus::kError);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kError);
  // Time going backwards is a backend error too.
  backend.recover();
  EXPECT_EQ(backend.read(0.002, state), HalStatus::kOk);
  EXPECT_EQ(backend.read(0.001, state), HalStatus::kError);
}

class SimPhysics : public ::testing::Test {
 protected:
  SimBackendConfig config;
  // Reads every millisecond for `seconds`, holding `tau`; returns the last state.
  JointState hold(SimBackend& backend, const Eigen::Vector3d& tau, double seconds, double t0 = 0.0) {
    JointState state;
    JointCommand command;
    command.tau_active = tau;
    const int n = static_cast<int>(std::lround(seconds / 1e-3));
    for (int k = 0; k <= n; ++k) {
      EXPECT_EQ(backend.read(t0 + k * 1e-3, state), HalStatus::kOk);
      if (backend.lifecycle_state() == LifecycleState::kActive) backend.write(t0 + k * 1e-3, command);
    }
    return state;
  }
};

TEST_F(SimPhysics, BrakesHoldTheArmAgainstGravity) {
  SimBackend backend{config};
  backend.configure();
  backend.activate();  // brakes still engaged
  const Eigen::Vector3d q0 = backend.true_q_active();
  hold(backend, Eigen::Vector3d::Zero(), 1.0);
  EXPECT_LT((backend.true_q_active() - q0).norm(), 1e-12);
}

TEST_F(SimPhysics, WithoutBrakesOrTorqueTheArmFalls) {
  SimBackend backend{config};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  const Eigen::Vector3d W0 = backend.true_wrist_position();
  hold(backend, Eigen::Vector3d::Zero(), 0.3);
  EXPECT_LT(backend.true_wrist_position().z(), W0.z() - 0.02);
}

TEST_F(SimPhysics, ExactGravityTorqueHoldsStill) {
  SimBackend backend{config};
  Kinematics kin{config.plant_model};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  const Eigen::Vector3d q0 = backend.true_q_active();
  hold(backend, kin.gravity_torque(q0), 2.0);
  EXPECT_LT((backend.true_q_active() - q0).norm(), 1e-9);
}

TEST_F(SimPhysics, MotorTorqueSaturates) {
  SimBackend backend{config};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  JointState state;
  backend.read(0.0, state);
  JointCommand command;
  command.tau_active << 1e3, -1e3, 1e3;
  backend.write(0.0, command);
  backend.read(1e-3, state);
  EXPECT_EQ(state.tau_active, Eigen::Vector3d(10.0, -20.0, 10.0));
}

TEST_F(SimPhysics, CoulombFrictionHoldsSmallImbalances) {
  config.coulomb_friction_nm = Eigen::Vector3d::Constant(0.3);
  SimBackend backend{config};
  Kinematics kin{config.plant_model};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  const Eigen::Vector3d q0 = backend.true_q_active();
  hold(backend, kin.gravity_torque(q0) + Eigen::Vector3d(0.2, -0.2, 0.2), 1.0);
  EXPECT_LT((backend.true_q_active() - q0).norm(), 1e-12);  // stuck: 0.2 < 0.3 N m
  hold(backend, kin.gravity_torque(q0) + Eigen::Vector3d(0.5, 0, 0), 0.2, 1.001);
  EXPECT_GT(backend.true_q_active()(0) - q0(0), 1e-3);  // 0.5 > 0.3 N m: it slides
}

TEST_F(SimPhysics, ExternalForceAtWristActsThroughJacobianTranspose) {
  config.coulomb_friction_nm.setZero();
  SimBackend backend{config};
  Kinematics kin{config.plant_model};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  const Eigen::Vector3d q0 = backend.true_q_active();
  const Eigen::Vector3d W0 = backend.true_wrist_position();
  const Eigen::Vector3d push(0.0, 0.0, 2.0);
  // Gravity compensated, the motors cancel the push through J_W^T: nothing moves.
  backend.set_external_wrist_force(push);
  hold(backend, kin.gravity_torque(q0) - kin.wrist_jacobian(q0).transpose() * push, 0.5);
  EXPECT_LT((backend.true_wrist_position() - W0).norm(), 1e-9);
  // Without the cancellation, W accelerates along the push.
  hold(backend, kin.gravity_torque(q0), 0.05, 0.501);
  const Eigen::Vector3d moved = backend.true_wrist_position() - W0;
  EXPECT_GT(moved.dot(push.normalized()), 0.8 * moved.norm());
}

TEST_F(SimPhysics, EncodersQuantizeAndNoiseIsSeeded) {
  SimBackend backend{config};
  backend.configure();
  JointState state;
  backend.read(0.0, state);
  for (int i = 0; i < 3; ++i) {
    const double resolution = config.plant_model.encoder_resolution_rad(i);
    EXPECT_LE(std::abs(state.q_active(i) - backend.true_q_active()(i)), 0.5 * resolution + 1e-15);
    EXPECT_NEAR(std::remainder(state.q_active(i) / resolution, 1.0), 0.0, 1e-6);
  }
  config.encoder_noise_std_counts = 3.0;
  config.noise_seed = 7;
  SimBackend a{config}, b{config};
  a.configure();
  b.configure();
  JointState sa, sb;
  double spread = 0.0;
  for (int k = 0; k < 50; ++k) {
    a.read(k * 1e-3, sa);
    b.read(k * 1e-3, sb);
    EXPECT_EQ(sa.q_active, sb.q_active);  // same seed, same noise
    spread = std::max(spread, std::abs(sa.q_active(0) - a.true_q_active()(0)));
  }
  EXPECT_GT(spread, 2.0 * config.plant_model.encoder_resolution_rad(0));
}

TEST_F(SimPhysics, PassiveWristFollowsTheEnvironment) {
  SimBackend backend{config};
  Kinematics kin{config.plant_model};
  backend.configure();
  backend.activate();
  backend.set_brakes(false);
  // Free space holds the probe orientation while the arm moves.
  const Eigen::Vector3d axis0 = NominalPose::probe_axis_in_base();
  backend.set_external_wrist_force(Eigen::Vector3d(0, 3.0, 0));
  const JointState s = hold(backend, kin.gravity_torque(backend.true_q_active()), 0.3);
  Vector6d q;
  q << s.q_active, s.q_passive;
  EXPECT_GT((backend.true_q_active() - NominalPose::active_joints_rad()).norm(), 0.01);
  EXPECT_LT((kin.probe_axis(q) - axis0).norm(), 1e-3);  // within encoder resolution
}

TEST(SimBackendConfigTest, RejectsBadValues) {
  SimBackendConfig config;
  config.physics_step_s = 0.0;
  EXPECT_THROW(SimBackend{config}, ConfigError);
  config = SimBackendConfig{};
  config.coulomb_friction_nm(1) = -0.1;
  EXPECT_THROW(SimBackend{config}, ConfigError);
  config = SimBackendConfig{};
  config.plant_model.links[0].mass_kg = NAN;
  EXPECT_THROW(SimBackend{config}, ConfigError);
  config = SimBackendConfig{};
  config.initial_joints_rad(2) = INFINITY;
  EXPECT_THROW(SimBackend{config}, ConfigError);
}

}  // namespace
}  // namespace freewrist
