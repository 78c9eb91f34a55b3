// The 1 kHz tick allocates nothing: counted over 10,000 ticks in every mode.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <new>

#include <Eigen/Core>

#include "alloc/alloc_counter.hpp"
#include "freewrist/control/supervisor.hpp"
#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/estimation/tissue_motion_estimator.hpp"
#include "freewrist/sim/sim_backend.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

TEST(NoAllocation, CounterSeesAllocations) {
  // The counter itself must be able to fail.
  testing::AllocationCounter counter;
  // Explicit calls: the compiler may elide a new-expression, never these.
  void* p = ::operator new(64);
  ::operator delete(p);
  EXPECT_EQ(counter.allocations(), 1u);
  Eigen::MatrixXd dynamic(7, 7);  // a dynamic Eigen matrix allocates
  dynamic.setZero();
  EXPECT_EQ(counter.allocations(), 2u);
}

TEST(NoAllocation, TenThousandTicksInEveryModeAllocateNothing) {
  SimBackend backend{SimBackendConfig{}};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  int k = 0;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(10);  // warm-up outside the count

  testing::AllocationCounter counter;
  run(2500);  // LOCKED
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, 5.0));
  run(2500);  // LOCKED, pushed
  ASSERT_EQ(supervisor.request_mode(Mode::kFree), CommandStatus::kAccepted);
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, 0.5));
  run(2500);  // FREE, gently pushed (5 N for 2.5 s would throw the arm into the wrist's singularity: a FAULT)
  backend.set_external_wrist_force(Eigen::Vector3d::Zero());
  ASSERT_EQ(supervisor.request_mode(Mode::kAdjustment), CommandStatus::kAccepted);
  ASSERT_EQ(supervisor.set_wrist_goal(supervisor.last_tick().O_W + Eigen::Vector3d(0.0, 0.01, 0.0)),
            CommandStatus::kAccepted);
  run(2500);  // ADJUSTMENT
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(supervisor.tick_count(), 10010u);
  EXPECT_NE(supervisor.mode(), Mode::kFault);
}

TEST(NoAllocation, FaultPathAllocatesNothing) {
  SimBackend backend{SimBackendConfig{}};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  supervisor.tick(1e-3);
  testing::AllocationCounter counter;
  supervisor.tick(0.5e-3);  // time going backwards: a latched fault
  for (int k = 2; k < 1000; ++k) supervisor.tick(k * 1e-3);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(supervisor.mode(), Mode::kFault);
}

/// The full loop of the product: tissue (a trocar), an estimator every 10
/// ticks, open-loop and closed-loop tip moves.
void expect_ticks_with_estimator_and_tip_moves_allocate_nothing(JacobianEstimator& estimator) {
  const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
  TissueEnvironmentConfig tissue_config;
  auto tissue = std::make_shared<TissueEnvironment>(tissue_config);
  TrocarConfig trocar;
  trocar.fulcrum_m = W0 + 0.2 * NominalPose::probe_axis_in_base();
  tissue->set_trocar(trocar);
  SimBackend backend{SimBackendConfig{}, tissue};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  supervisor.attach_estimator(&estimator);
  int k = 0;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(20);
  TipMoveRequest request;
  request.O_T_target = supervisor.last_tick().O_T + supervisor.insertion_frame().vector_to_base(
                                                        Eigen::Vector3d(0.002, 0.0, -0.001));
  ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted);
  testing::AllocationCounter counter;
  run(4000);  // open loop
  const std::size_t open_loop = counter.allocations();
  request.law = TipLaw::kClosedLoop;
  ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted);
  testing::AllocationCounter counter2;
  run(6000);  // closed loop
  EXPECT_EQ(open_loop, 0u) << estimator.name();
  EXPECT_EQ(counter2.allocations(), 0u) << estimator.name();
  EXPECT_GT(estimator.health().updates_applied, 10u) << estimator.name();
  EXPECT_GT(estimator.health().skipped, 10u) << estimator.name();  // the still phases ran too
  EXPECT_NE(supervisor.mode(), Mode::kFault) << estimator.name();
}

TEST(NoAllocation, TicksWithTheEstimatorAndTipMovesAllocateNothing) {
  BroydenEstimator broyden(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal());
  expect_ticks_with_estimator_and_tip_moves_allocate_nothing(broyden);
}

TEST(NoAllocation, TicksWithTheTissueMotionEstimatorAllocateNothing) {
  TissueMotionEstimator tissue_motion(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal());
  expect_ticks_with_estimator_and_tip_moves_allocate_nothing(tissue_motion);
}

// An estimator that models the tissue's motion (a constant drift and a
// breathing that turns with the calls), for the closed loop's feed-forward.
class ModelledTissue final : public JacobianEstimator {
 public:
  explicit ModelledTissue(const Eigen::Matrix3d& J) : JacobianEstimator("ModelledTissue", J, 1e-4, {}) {}
  const char* name() const noexcept override { return "modelled-tissue"; }
  EstimatorStatus update(const Eigen::Vector3d&, const Eigen::Vector3d&) noexcept override {
    phase_ += 0.02;
    return finish(EstimatorStatus::kUpdated);
  }
  std::unique_ptr<JacobianEstimator> clone() const override { return std::make_unique<ModelledTissue>(*this); }
  TissueMotionEstimate tissue_motion() const noexcept override {
    TissueMotionEstimate d;
    d.modelled = true;
    d.I_breathing_m = Eigen::Vector3d(1e-3 * std::sin(phase_), 0.0, 0.0);
    d.I_displacement_m = d.I_breathing_m;
    d.I_velocity_m_s = Eigen::Vector3d(2e-3 * std::cos(phase_), 0.0, 1e-5);
    d.breathing_frequency_hz = 0.3;
    return d;
  }

 private:
  double phase_ = 0.0;
};

TEST(NoAllocation, IdentificationRigidOpenLoopFeedForwardAndTissueTargetsAllocateNothing) {
  const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
  auto tissue = std::make_shared<TissueEnvironment>(TissueEnvironmentConfig{});
  TrocarConfig trocar;
  trocar.fulcrum_m = W0 + 0.2 * NominalPose::probe_axis_in_base();
  tissue->set_trocar(trocar);
  SimBackend backend{SimBackendConfig{}, tissue};
  ControllerConfig config;
  ASSERT_EQ(config.targeting.open_loop_model, OpenLoopModel::kRigidProbe);
  ASSERT_TRUE(config.targeting.identification.enabled);
  Supervisor supervisor(backend, ApolloModel{}, config);
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  // Broyden from an ill-conditioned J: the identification motion first.
  BroydenEstimator broyden(Eigen::Vector3d(-0.02, 1.0, -0.02).asDiagonal());
  ModelledTissue modelled(Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal());
  supervisor.attach_estimator(&broyden);
  int k = 0;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(20);
  const auto lateral = [&](double x, double z) {
    const Eigen::Vector3d I_offset(x, 0.0, z);
    const Eigen::Vector3d O_target = supervisor.last_tick().O_T + supervisor.insertion_frame().vector_to_base(I_offset);
    return O_target;
  };
  TipMoveRequest request;
  request.O_T_target = lateral(0.002, -0.001);
  request.law = TipLaw::kOpenLoop;
  testing::AllocationCounter counter;
  ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted);
  ASSERT_TRUE(supervisor.move_result().identified);
  run(8000);  // identification, then the rigid-probe open loop
  const std::size_t identified = counter.allocations();
  EXPECT_GT(supervisor.move_result().estimator_updates, 5);
  supervisor.attach_estimator(&modelled);  // (between ticks; allocation-free too)
  request.O_T_target = lateral(-0.002, 0.0);
  request.law = TipLaw::kClosedLoop;
  request.target_frame = TargetFrame::kTissue;
  ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted);
  run(4000);  // closed loop, tissue-attached target, feed-forward
  EXPECT_TRUE(supervisor.tissue_motion().modelled);
  request.target_frame = TargetFrame::kBase;
  ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted);
  run(4000);  // closed loop, base-frame target, feed-forward
  EXPECT_EQ(identified, 0u);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_NE(supervisor.mode(), Mode::kFault);
}

}  // namespace
}  // namespace freewrist
