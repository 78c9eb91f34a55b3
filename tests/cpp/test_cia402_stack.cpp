// The paper's LOCKED and FREE behaviours (test_supervisor.cpp, SupervisorOnSim)
// reproduced end to end through the CiA 402 stack:
//   Supervisor -> Cia402Backend -> CAN frames -> simulated drives -> physics,
// with the same thresholds, and compared row by row with SimBackend.
//
// The stacks differ by the drives' quantization only. Positions: the drives
// count 819200 per joint revolution, SimBackend rounds to the same grid, so
// the readings are identical. Torque: the drives take per mille of rated
// torque, q = (0.01, 0.02, 0.01) N m per joint, so each command is off by at
// most q/2. Two checks follow:
//  1. against a SimBackend whose commands are rounded to that same grid, the
//     CiA 402 stack gives the same trajectory to 1e-9 m (the CANopen layer
//     itself adds nothing: scaling, state machine, SYNC timing are exact);
//  2. against the plain SimBackend the difference is bounded by what a torque
//     error of q/2 per joint can do (bounds derived in the tests below).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <memory>

#include <Eigen/Dense>

#include "freewrist/sim/cia402_session.hpp"
#include "freewrist/sim/sim_session.hpp"

namespace freewrist {
namespace {

/// SimBackend with every torque command rounded to the drives' per-mille grid,
/// and a brake release that takes effect one period later: on the bus the
/// supervisor's write (RPDO + SYNC, which starts the period) goes out before
/// its set_brakes(false) (RPDO2), so the first period after enable runs braked.
class PermilleSimBackend final : public JointBackend {
 public:
  PermilleSimBackend(const SimBackendConfig& plant, const Cia402Config& drives) : sim(plant), drives_(drives) {}
  SimBackend sim;

 protected:
  bool on_configure() override { return sim.configure() == HalStatus::kOk; }
  bool on_activate() override { return sim.activate() == HalStatus::kOk; }
  bool on_deactivate() override { return sim.deactivate() == HalStatus::kOk; }
  bool on_recover() override { return sim.recover() == HalStatus::kOk; }
  void on_error() noexcept override { sim.signal_error(); }
  bool do_read(double t, JointState& s) noexcept override {
    const bool ok = sim.read(t, s) == HalStatus::kOk;
    if (release_pending_) sim.set_brakes(false);
    release_pending_ = false;
    return ok;
  }
  bool do_write(double t, const JointCommand& c) noexcept override {
    JointCommand q;
    for (int i = 0; i < 3; ++i) {
      const double unit = drives_.drives[i].joint_nm_per_permille();
      q.tau_active(i) = std::round(c.tau_active(i) / unit) * unit;
    }
    return sim.write(t, q) == HalStatus::kOk;
  }
  bool do_set_brakes(bool engaged) noexcept override {
    release_pending_ = !engaged;
    return !engaged || sim.set_brakes(true) == HalStatus::kOk;
  }

 private:
  Cia402Config drives_;
  bool release_pending_ = false;
};

/// The SimSession loop over any backend whose physics is `sim`.
struct Loop {
  Supervisor supervisor;
  SimBackend& sim;
  long long k = 0;
  Loop(JointBackend& backend, SimBackend& physics)
      : supervisor(backend, ApolloModel{}, ControllerConfig{}), sim(physics) {}
  MatrixX3dRowMajor run(int n, const Eigen::Vector3d& force) {
    MatrixX3dRowMajor W(n, 3);
    sim.set_external_wrist_force(force);
    for (int i = 0; i < n; ++i) {
      supervisor.tick(static_cast<double>(++k) * 1e-3);
      W.row(i) = sim.true_wrist_position().transpose();
    }
    return W;
  }
  Eigen::Vector3d last_q() const { return supervisor.last_state().q_active; }
};

std::string sci(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.3e", v);
  return text;
}

double max_distance(const MatrixX3dRowMajor& a, const MatrixX3dRowMajor& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

/// The torque quantum q_i / 2 per joint, and its worst effect as a force at W: max over the
/// corners of the box |d_i| <= q_i / 2 of |J_W^-T d|.
double worst_force_at_w_n(const Cia402Config& config) {
  Kinematics kin{ApolloModel{}};
  const Eigen::Matrix3d JinvT = kin.wrist_jacobian(NominalPose::active_joints_rad()).transpose().inverse();
  double worst = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    Eigen::Vector3d d;
    for (int i = 0; i < 3; ++i) d(i) = ((corner >> i) & 1 ? 0.5 : -0.5) * config.drives[i].joint_nm_per_permille();
    worst = std::max(worst, (JinvT * d).norm());
  }
  return worst;
}

class SupervisorOnCia402 : public ::testing::Test {
 protected:
  Cia402SimSession session;
  SimSession reference{SimBackendConfig{}, ApolloModel{}, ControllerConfig{}};
  void SetUp() override {
    ASSERT_EQ(session.enable(), CommandStatus::kAccepted) << session.backend().error_message();
    ASSERT_EQ(reference.enable(), CommandStatus::kAccepted);
    ASSERT_EQ(session.supervisor().mode(), Mode::kLocked);
  }
  static double max_deviation(const Trajectory& tr, const Eigen::Vector3d& from) {
    return (tr.O_W_true.rowwise() - from.transpose()).rowwise().norm().maxCoeff();
  }
};

TEST_F(SupervisorOnCia402, TheStartingPoseIsReadExactlyAsOnSimBackend) {
  // Same encoder grid: the first reading is bit for bit SimBackend's.
  EXPECT_EQ(session.supervisor().last_state().q_active, reference.supervisor().last_state().q_active);
  EXPECT_EQ(session.supervisor().last_state().q_passive, reference.supervisor().last_state().q_passive);
  EXPECT_EQ(session.supervisor().last_tick().O_W_setpoint, reference.supervisor().last_tick().O_W_setpoint);
  EXPECT_EQ(session.backend().lifecycle_state(), LifecycleState::kActive);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(session.backend().drive_state(i), canopen::DriveState::kOperationEnabled);
  EXPECT_FALSE(session.rig().physics().brakes_engaged());
}

TEST_F(SupervisorOnCia402, LockedHoldsItsSetpoint) {
  const Eigen::Vector3d W0 = session.rig().physics().true_wrist_position();
  const Trajectory tr = session.run(3000);
  const Trajectory ref = reference.run(3000);
  EXPECT_LT(max_deviation(tr, W0), 1e-5);
  EXPECT_TRUE((tr.mode.array() == static_cast<int>(Mode::kLocked)).all());
  RecordProperty("locked_hold_max_deviation_m_cia402", sci(max_deviation(tr, W0)));
  RecordProperty("locked_hold_max_deviation_m_sim", sci(max_deviation(ref, W0)));
}

TEST_F(SupervisorOnCia402, LockedResistsA5NPushSoftlyAndIntegralRemovesStaticError) {
  const Eigen::Vector3d W_set = session.supervisor().last_tick().O_W_setpoint;
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  const Trajectory tr = session.run(8000, push);
  const Trajectory ref = reference.run(8000, push);
  const Eigen::VectorXd error = (tr.O_W_true.rowwise() - W_set.transpose()).rowwise().norm();
  EXPECT_GT(error.maxCoeff(), 5e-3);
  EXPECT_LT(error.maxCoeff(), 20e-3);
  EXPECT_LT(error.tail(1000).maxCoeff(), 1e-4);
  EXPECT_LT(tr.qd_filtered.bottomRows(1000).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_TRUE((tr.status.array() != static_cast<int>(TickStatus::kFault)).all());

  // Against SimBackend: the per-mille rounding is a torque disturbance of at most
  // q/2 per joint, i.e. a force at W of at most F_q = max |J_W^-T d|. The
  // LOCKED spring k_p = 300 N/m answers a constant force with at most F_q / k_p
  // before the integral removes it; allow twice that for the transient overshoot.
  const double bound = 2.0 * worst_force_at_w_n(session.backend().config()) / ControllerConfig{}.impedance.stiffness_n_m;
  const double difference = max_distance(tr.O_W_true, ref.O_W_true);
  EXPECT_LT(difference, bound);
  const Eigen::VectorXd ref_error = (ref.O_W_true.rowwise() - W_set.transpose()).rowwise().norm();
  EXPECT_NEAR(error.maxCoeff(), ref_error.maxCoeff(), bound);
  RecordProperty("locked_push_peak_m_cia402", sci(error.maxCoeff()));
  RecordProperty("locked_push_peak_m_sim", sci(ref_error.maxCoeff()));
  RecordProperty("locked_push_static_m_cia402", sci(error.tail(1000).maxCoeff()));
  RecordProperty("locked_push_static_m_sim", sci(ref_error.tail(1000).maxCoeff()));
  RecordProperty("locked_push_max_difference_m", sci(difference));
  RecordProperty("locked_push_bound_m", sci(bound));
}

TEST_F(SupervisorOnCia402, FreeNeitherFallsNorDriftsAndYieldsToASmallPush) {
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  ASSERT_EQ(reference.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Eigen::Vector3d W0 = session.rig().physics().true_wrist_position();
  const Trajectory still = session.run(5000);
  const Trajectory ref_still = reference.run(5000);
  EXPECT_LT(max_deviation(still, W0), 1e-3);  // < 1 mm over 5 s
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 2.0, 0.0;
  const Trajectory pushed = session.run(1000, push);
  const Trajectory ref_pushed = reference.run(1000, push);
  const Eigen::Vector3d moved = session.rig().physics().true_wrist_position() - W0;
  const Eigen::Vector3d ref_moved = reference.backend().true_wrist_position() - W0;
  EXPECT_GT(moved.y(), 0.01);

  // Still: the rounding error (<= 0.01 N m) is below the joints' Coulomb
  // friction (0.05 N m), so neither stack moves: the same to within 1 um.
  EXPECT_LT(max_distance(still.O_W_true, ref_still.O_W_true), 1e-6);
  // Pushed: gravity compensation only, nothing pulls the two back together.
  // A torque error of at most q_i / 2 against the viscous friction b = 0.3 N m s
  // gives at most q_i / (2 b) of joint speed, i.e. |J_W q / (2 b)| at W, over the 1 s push.
  Kinematics kin{ApolloModel{}};
  const Eigen::Matrix3d J = kin.wrist_jacobian(NominalPose::active_joints_rad());
  Eigen::Vector3d q_half;
  for (int i = 0; i < 3; ++i) q_half(i) = 0.5 * session.backend().config().drives[i].joint_nm_per_permille();
  const double b = SimBackendConfig{}.viscous_friction_nm_s_rad.minCoeff();
  const double bound = (J.cwiseAbs() * q_half).norm() / b * 1.0;
  const double difference = max_distance(pushed.O_W_true, ref_pushed.O_W_true);
  EXPECT_LT(difference, bound);
  RecordProperty("free_still_drift_m_cia402", sci(max_deviation(still, W0)));
  RecordProperty("free_still_drift_m_sim", sci(max_deviation(ref_still, W0)));
  RecordProperty("free_push_moved_y_m_cia402", sci(moved.y()));
  RecordProperty("free_push_moved_y_m_sim", sci(ref_moved.y()));
  RecordProperty("free_push_max_difference_m", sci(difference));
  RecordProperty("free_push_bound_m", sci(bound));
}

TEST(Cia402StackExactness, SameAsSimBackendWithPermilleTorquesToTheNanometre) {
  // The CANopen layer adds nothing but the drives' quantization.
  const Cia402Config config = Cia402Config::apollo();
  Cia402SimSession session(config);
  PermilleSimBackend quantized(SimBackendConfig{}, config);
  Loop loop(quantized, quantized.sim);
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
  ASSERT_EQ(loop.supervisor.enable(0.0), CommandStatus::kAccepted);
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  Trajectory a = session.run(4000, push);
  MatrixX3dRowMajor b = loop.run(4000, Eigen::Vector3d(0.0, 0.0, -5.0));
  EXPECT_LT(max_distance(a.O_W_true, b), 1e-9);
  // FREE under the same push (a force changed between runs would reach the
  // rig's physics one period late, see Cia402SimSession::run).
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  ASSERT_EQ(loop.supervisor.request_mode(Mode::kFree), CommandStatus::kAccepted);
  a = session.run(2000, push);
  b = loop.run(2000, Eigen::Vector3d(0.0, 0.0, -5.0));
  EXPECT_GT((b.row(1999) - b.row(0)).norm(), 0.01);  // it moved: a real test of the FREE dynamics
  EXPECT_LT(max_distance(a.O_W_true, b), 1e-9);
  RecordProperty("permille_sim_max_difference_m", sci(max_distance(a.O_W_true, b)));
  // The commanded torques are on the grid the drives receive.
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(session.rig().applied_torque()(i) / config.drives[i].joint_nm_per_permille(),
                std::round(session.rig().applied_torque()(i) / config.drives[i].joint_nm_per_permille()), 1e-9);
}

TEST(Cia402StackTiming, AOnePeriodMeasurementDelayStillHoldsAndYields) {
  // kAtSync: the drives sample at the SYNC, the controller sees each state one
  // period late (a master that sends SYNC after its RPDOs). The behaviours hold.
  const auto make = [] {
    return std::make_unique<Cia402SimSession>(Cia402Config::apollo(), SimBackendConfig{}, ApolloModel{},
                                              ControllerConfig{}, nullptr, RigTiming::kAtSync);
  };
  auto locked = make();
  ASSERT_EQ(locked->enable(), CommandStatus::kAccepted);
  const Eigen::Vector3d W_set = locked->supervisor().last_tick().O_W_setpoint;
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  const Trajectory tr = locked->run(8000, push);
  const Eigen::VectorXd error = (tr.O_W_true.rowwise() - W_set.transpose()).rowwise().norm();
  EXPECT_GT(error.maxCoeff(), 5e-3);
  EXPECT_LT(error.maxCoeff(), 20e-3);
  EXPECT_LT(error.tail(1000).maxCoeff(), 1e-4);
  EXPECT_NE(locked->supervisor().mode(), Mode::kFault);

  auto free = make();
  ASSERT_EQ(free->enable(), CommandStatus::kAccepted);
  ASSERT_EQ(free->supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Eigen::Vector3d W0 = free->rig().physics().true_wrist_position();
  const Trajectory still = free->run(5000);
  EXPECT_LT((still.O_W_true.rowwise() - W0.transpose()).rowwise().norm().maxCoeff(), 1e-3);
  MatrixX3dRowMajor side(1, 3);
  side << 0.0, 2.0, 0.0;
  free->run(1000, side);
  EXPECT_GT(free->rig().physics().true_wrist_position().y() - W0.y(), 0.01);
  EXPECT_NE(free->supervisor().mode(), Mode::kFault);
}

TEST(Cia402StackEncoders, Cia406NodesAndReversedDirectionsReadTheSame) {
  // Wrist encoders on CiA 406 nodes, a reversed motor and an offset: the
  // controller still reads SimBackend's angles. Two more nodes do not fit a
  // 1 ms SYNC on 1 Mbit/s (the configuration refuses it): 2 ms here, on one bus.
  Cia402Config config = Cia402Config::apollo();
  config.second_interface.clear();
  config.drives[2].bus = 0;
  config.sync_period_us = 2000;
  ControllerConfig controller;
  controller.period_s = 2e-3;
  config.wrist[0].source = WristEncoderSource::kCia406;
  config.wrist[0].node_id = 0x10;
  config.wrist[2].source = WristEncoderSource::kCia406;
  config.wrist[2].node_id = 0x12;
  config.wrist[2].direction = -1;
  config.wrist[2].offset_counts = 1000;
  config.drives[1].direction = -1;
  config.drives[1].position_offset_counts = -4242;
  EXPECT_THROW(Cia402SimSession{[&] {
                 Cia402Config fast = config;
                 fast.sync_period_us = 1000;
                 return fast;
               }()},
               ConfigError);
  Cia402SimSession session(config, SimBackendConfig{}, ApolloModel{}, controller);
  SimSession reference{SimBackendConfig{}, ApolloModel{}, controller};
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted) << session.backend().error_message();
  ASSERT_EQ(reference.enable(), CommandStatus::kAccepted);
  EXPECT_LT((session.supervisor().last_state().q_active - reference.supervisor().last_state().q_active).norm(), 1e-12);
  EXPECT_LT((session.supervisor().last_state().q_passive - reference.supervisor().last_state().q_passive).norm(), 1e-12);
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  const Trajectory tr = session.run(3000, push);
  const Trajectory ref = reference.run(3000, push);
  EXPECT_LT(max_distance(tr.O_W_true, ref.O_W_true), 2.0 * worst_force_at_w_n(config) / 300.0);
  ASSERT_NE(session.rig().encoder(0), nullptr);
  EXPECT_GT(session.rig().encoder(0)->tpdos_sent(), 1500u);  // every 2nd SYNC (wrist_every_n_syncs)
  EXPECT_LT(session.rig().encoder(0)->tpdos_sent(), 1510u);
  EXPECT_EQ(session.rig().encoder(1), nullptr);
}

}  // namespace
}  // namespace freewrist
