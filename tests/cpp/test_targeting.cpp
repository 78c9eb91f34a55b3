// Tip targeting in the supervisor: refusals (the robot holds), the open-loop
// law of Eq. 4 against a known J, the closed loop of Eq. 18, move endings.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/estimation/fixed_estimator.hpp"
#include "freewrist/sim/sim_session.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(TargetingWorkspace, ConeDepthAndTipMobility) {
  const Eigen::Vector3d W(0, 0, 0), T(0.25, 0, 0);
  const TargetingWorkspace ws = TargetingWorkspace::around_probe(W, T, 0.2, 0.01);
  EXPECT_EQ(ws.check(T), WorkspaceCheck::kInside);
  EXPECT_EQ(ws.check(T + Eigen::Vector3d(0, 0.009, 0)), WorkspaceCheck::kInside);
  EXPECT_EQ(ws.check(T + Eigen::Vector3d(0, 0.011, 0)), WorkspaceCheck::kOutsideTipMobility);
  EXPECT_EQ(ws.check(Eigen::Vector3d(0.19, 0, 0)), WorkspaceCheck::kOutsideDepth);  // behind the apex
  EXPECT_EQ(ws.check(Eigen::Vector3d(0.45, 0, 0)), WorkspaceCheck::kOutsideDepth);  // beyond the truncation
  // 20 deg half angle from the apex at 0.2 m: at 5 cm depth, 18.2 mm lateral is the border.
  TargetingWorkspace wide = ws;
  wide.tip_mobility_radius_m = 0.0;
  EXPECT_EQ(wide.check(Eigen::Vector3d(0.25, 0.0, 0.018)), WorkspaceCheck::kInside);
  EXPECT_EQ(wide.check(Eigen::Vector3d(0.25, 0.0, 0.0185)), WorkspaceCheck::kOutsideCone);
  EXPECT_EQ(wide.check(Eigen::Vector3d(kNaN, 0, 0)), WorkspaceCheck::kNonFinite);
  TargetingWorkspace bad = ws;
  bad.half_angle_rad = 2.0;
  EXPECT_THROW(bad.validate(), ConfigError);
  EXPECT_THROW(TargetingWorkspace::around_probe(W, W, 0.2, 0.01), ConfigError);
}

// A rigid trocar 0.2 m from W: the exact lever arm, J = diag(-0.25, 1, -0.25).
class TargetingOnTrocar : public ::testing::Test {
 protected:
  void SetUp() override {
    const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
    const Eigen::Vector3d axis = NominalPose::probe_axis_in_base();
    TissueEnvironmentConfig config;
    config.probe_length_m = ApolloModel{}.probe_length_m();
    auto tissue = std::make_shared<TissueEnvironment>(config);
    TrocarConfig trocar;
    trocar.fulcrum_m = W0 + 0.2 * axis;
    tissue->set_trocar(trocar);
    // The paper's laws: Eq. 4 linear, refusals at once (test_tip_control.cpp has what goes beyond).
    ControllerConfig paper;
    paper.targeting.open_loop_model = OpenLoopModel::kLinear;
    paper.targeting.identification.enabled = false;
    session = std::make_unique<SimSession>(SimBackendConfig{}, ApolloModel{}, paper, tissue);
    ASSERT_EQ(session->enable(), CommandStatus::kAccepted);
    session->run(200);
  }
  Supervisor& sup() { return session->supervisor(); }
  Eigen::Vector3d T() { return sup().last_tick().O_T; }
  Eigen::Vector3d lateral(double x, double z) { return sup().insertion_frame().vector_to_base(Eigen::Vector3d(x, 0, z)); }
  std::unique_ptr<SimSession> session;
  const Eigen::Matrix3d lever_arm = Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal();
};

TEST_F(TargetingOnTrocar, RefusalsKeepTheRobotLockedWhereItIs) {
  const Eigen::Vector3d W_before = sup().last_tick().O_W;
  TipMoveRequest request;
  request.O_T_target = T() + lateral(0.002, 0.0);
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedNoEstimator);
  auto estimator = std::make_shared<FixedEstimator>(lever_arm);
  sup().attach_estimator(estimator);
  request.O_T_target(1) = kNaN;
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedInvalid);
  request.O_T_target = T() + lateral(0.0, 0.05);  // 5 cm sideways: outside the 40 deg cone
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedOutsideWorkspace);
  EXPECT_EQ(sup().last_workspace_check(), WorkspaceCheck::kOutsideCone);
  request.O_T_target = T() + lateral(0.018, 0.0);  // J^-1 asks 72 mm of W: too large a step
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedStepTooLarge);
  // An ill-conditioned J: refused rather than a huge step.
  sup().attach_estimator(std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.01, 1.0, -0.25).asDiagonal()));
  request.O_T_target = T() + lateral(0.001, 0.0);
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedIllConditioned);
  // Through it all the robot stayed LOCKED at its set-point.
  EXPECT_EQ(sup().mode(), Mode::kLocked);
  session->run(500);
  EXPECT_LT((sup().last_tick().O_W - W_before).norm(), 1e-4);
  // From FREE a refusal locks the robot too.
  sup().request_mode(Mode::kFree);
  request.O_T_target(0) = kNaN;
  EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedInvalid);
  EXPECT_EQ(sup().mode(), Mode::kLocked);
}

TEST_F(TargetingOnTrocar, OpenLoopWithTheTrueJReachesTheTarget) {
  sup().attach_estimator(std::make_shared<FixedEstimator>(lever_arm));
  TipMoveRequest request;
  request.O_T_target = T() + lateral(0.004, -0.003);
  request.law = TipLaw::kOpenLoop;
  request.tolerance_m = 0.2e-3;
  const Eigen::Vector3d W_start = sup().last_tick().O_W;
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  EXPECT_EQ(sup().mode(), Mode::kAdjustment);
  // Eq. 4: W_goal = W_0 + J^-1 (T_d - T_0), in the base frame.
  const Eigen::Matrix3d O_J = sup().insertion_frame().J_to_base(lever_arm);
  EXPECT_LT((sup().move_result().O_W_goal - (W_start + O_J.inverse() * (request.O_T_target - T()))).norm(), 1e-12);
  const Eigen::Vector3d T_start = T();
  const Trajectory tr = session->run_until_move_ends(20000);
  const MoveResult& r = sup().move_result();
  EXPECT_EQ(r.outcome, MoveOutcome::kArrived);
  EXPECT_EQ(sup().mode(), Mode::kLocked);  // holds where the move ended
  // The lever arm is exact to first order: laterally only W's friction stick band (x 0.25) remains.
  const Eigen::Vector3d I_error =
      sup().insertion_frame().vector_to_insertion(r.O_T_end - request.O_T_target);
  EXPECT_LT(std::hypot(I_error.x(), I_error.z()), 0.2e-3);
  // Axially, the probe slides out of the trocar as W leaves the axis (second order: d - sqrt(d^2 + dW^2)).
  const double dW = (r.O_W_goal - W_start).norm();
  EXPECT_NEAR(I_error.y(), -(std::sqrt(0.2 * 0.2 + dW * dW) - 0.2) * (1.0 + 0.05 / 0.2), 0.3e-3);
  EXPECT_NEAR((r.O_T_end - T_start).norm(), 0.005, 1.5e-3);
  // Never a step: during the move the set-point of W moves with bounded speed.
  double max_speed = 0.0;
  for (Eigen::Index k = 1; k < tr.size(); ++k)
    if (tr.move(k) == static_cast<int>(MoveOutcome::kActive))
      max_speed = std::max(max_speed, (tr.O_W_setpoint.row(k) - tr.O_W_setpoint.row(k - 1)).norm() / 1e-3);
  EXPECT_LE(max_speed, ControllerConfig{}.adjustment.max_speed_m_s + 1e-9);
}

TEST_F(TargetingOnTrocar, ClosedLoopConvergesBelowATenthOfAMillimetreEvenWithAWrongJ) {
  // A J 50 % too large: Eq. 18's integral still removes the error.
  sup().attach_estimator(std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.375, 1.0, -0.375).asDiagonal()));
  TipMoveRequest request;
  request.O_T_target = T() + lateral(-0.003, 0.002);
  request.law = TipLaw::kClosedLoop;
  request.tolerance_m = 0.1e-3;
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  session->run_until_move_ends(40000);
  const MoveResult& r = sup().move_result();
  EXPECT_EQ(r.outcome, MoveOutcome::kArrived);
  EXPECT_LT(r.tip_error_m, 0.1e-3);
  EXPECT_TRUE(std::isfinite(r.time_to_half_mm_s));
}

TEST_F(TargetingOnTrocar, ClosedLoopWithAnUpdatedJIsFasterThanWithAWrongFixedOne) {
  const auto time_to_half_mm = [&](std::shared_ptr<JacobianEstimator> estimator) {
    SetUp();
    sup().attach_estimator(std::move(estimator));
    TipMoveRequest request;
    request.O_T_target = T() + lateral(0.003, 0.0);
    request.law = TipLaw::kClosedLoop;
    EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
    session->run_until_move_ends(40000);
    return sup().move_result().time_to_half_mm_s;
  };
  const Eigen::Matrix3d too_large = Eigen::Vector3d(-1.55, 1.0, -1.55).asDiagonal();
  const double fixed = time_to_half_mm(std::make_shared<FixedEstimator>(too_large));
  const double updated = time_to_half_mm(std::make_shared<BroydenEstimator>(too_large));
  EXPECT_LT(updated * 2.0, fixed);
}

TEST_F(TargetingOnTrocar, MovesEndOnTimeoutOnAbortAndOnFault) {
  sup().attach_estimator(std::make_shared<FixedEstimator>(lever_arm));
  TipMoveRequest request;
  request.O_T_target = T() + lateral(0.002, 0.0);
  request.law = TipLaw::kClosedLoop;
  request.timeout_s = 0.05;
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  session->run_until_move_ends(1000);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kTimeout);
  EXPECT_EQ(sup().mode(), Mode::kLocked);

  request.timeout_s = 20.0;
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  session->run(10);
  sup().request_mode(Mode::kFree);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kAborted);

  sup().request_mode(Mode::kLocked);
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  session->run(10);
  session->backend().signal_error();
  session->run(2);
  EXPECT_EQ(sup().mode(), Mode::kFault);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kFault);
}

TEST_F(TargetingOnTrocar, TheEstimatorRunsEveryTenTicksInTheInsertionFrame) {
  auto broyden = std::make_shared<BroydenEstimator>(Eigen::Vector3d(-1.0, 1.0, -1.0).asDiagonal());
  sup().attach_estimator(broyden);
  sup().request_mode(Mode::kAdjustment);
  const Eigen::Vector3d W0 = sup().last_tick().O_W;
  sup().set_wrist_goal(W0 + lateral(0.01, 0.0));  // Broyden learns along the directions W moves in:
  session->run(1500);
  sup().set_wrist_goal(W0 + lateral(0.01, -0.01));  // x, then z
  session->run(1500);
  // 300 estimator calls in 3000 ticks; the lateral J converges toward the lever arm.
  const EstimatorHealth h = broyden->health();
  EXPECT_EQ(h.updates_applied + h.skipped + h.rejected + h.reverted + h.primed, 300u);
  EXPECT_GT(h.updates_applied, 50u);
  EXPECT_NEAR(broyden->J()(0, 0), -0.25, 0.05);
  EXPECT_NEAR(broyden->J()(2, 2), -0.25, 0.05);
}

}  // namespace
}  // namespace freewrist
