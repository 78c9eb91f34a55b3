// Tip control beyond the paper (docs/control.md, "Tip targeting"): the
// rigid-probe model of the open loop and its exact inverse, the identification
// motion before a refusal, learning while LOCKED, the W travel bound, the
// closed loop's feed-forward of the tissue's own motion and tissue-attached
// targets.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/estimation/fixed_estimator.hpp"
#include "freewrist/sim/sim_session.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Eigen::Matrix3d random_J(std::mt19937& rng) {
  std::uniform_real_distribution<double> lateral(-1.6, -0.05), coupling(-0.1, 0.1);
  Eigen::Matrix3d J;
  J << lateral(rng), coupling(rng), coupling(rng), coupling(rng), 1.0 + coupling(rng), coupling(rng), coupling(rng),
      coupling(rng), lateral(rng);
  return J;
}

// ---------------------------------------------------------------- the rigid-probe model

TEST(RigidProbeModel, AnalyticJacobianMatchesFiniteDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d W0(unit(rng), unit(rng), unit(rng));
    const Eigen::Vector3d T0 = W0 + (0.15 + 0.1 * std::abs(unit(rng))) * Eigen::Vector3d::Random().normalized();
    RigidProbeModel model;
    ASSERT_TRUE(model.set(W0, T0, random_J(rng)));
    const Eigen::Vector3d dW = 0.02 * Eigen::Vector3d(unit(rng), unit(rng), unit(rng));
    const Eigen::Matrix3d analytic = model.jacobian(dW);
    Eigen::Matrix3d numeric;
    const double h = 1e-7;
    for (int j = 0; j < 3; ++j) {
      const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(j);
      numeric.col(j) = (model.tip(dW + e) - model.tip(dW - e)) / (2 * h);
    }
    EXPECT_LT((analytic - numeric).norm(), 1e-6) << "trial " << trial;
  }
}

TEST(RigidProbeModel, IsJAtTheStartWithTheRigidAxialRowAndKeepsTheProbeLength) {
  std::mt19937 rng(5);
  const Eigen::Vector3d W0(0.1, -0.2, 0.3), T0 = W0 + 0.25 * Eigen::Vector3d(0.6, 0.0, 0.8);
  const Eigen::Vector3d u0 = (T0 - W0).normalized();
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix3d J = random_J(rng);
    RigidProbeModel model;
    ASSERT_TRUE(model.set(W0, T0, J));
    EXPECT_LT((model.tip(Eigen::Vector3d::Zero()) - T0).norm(), 1e-15);
    const Eigen::Matrix3d expected = J - u0 * (u0.transpose() * J - u0.transpose());
    EXPECT_LT((model.jacobian(Eigen::Vector3d::Zero()) - expected).norm(), 1e-12);
    const Eigen::Vector3d dW = 0.03 * Eigen::Vector3d::Random();
    EXPECT_NEAR((model.tip(dW) - (W0 + dW)).norm(), 0.25, 1e-12);  // a rigid probe
  }
}

TEST(RigidProbeModel, SolveIsTheExactInverse) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> offset(-0.03, 0.03);
  const Eigen::Vector3d W0(0.0, 0.0, 0.0), T0(0.0, 0.25, 0.0);
  int tried = 0, solved = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Eigen::Matrix3d J = random_J(rng);
    RigidProbeModel model;
    ASSERT_TRUE(model.set(W0, T0, J));
    const Eigen::Vector3d target = T0 + Eigen::Vector3d(offset(rng), 0.2 * offset(rng), offset(rng));
    const Eigen::Vector3d linear = J.inverse() * (target - T0);
    if (linear.norm() > 0.04) continue;  // (beyond, a coupled J can fold the model: no solution)
    ++tried;
    Eigen::Vector3d dW;
    if (!model.solve(target, linear, dW)) continue;
    ++solved;
    EXPECT_LT((model.tip(dW) - target).norm(), 1e-9);
  }
  EXPECT_GT(tried, 100);
  EXPECT_GE(solved, tried - 2);  // the open loop falls back to Eq. 4 where it has none
}

TEST(RigidProbeModel, HostileInputsAreRefusedNotNaN) {
  RigidProbeModel model;
  const Eigen::Vector3d W0 = Eigen::Vector3d::Zero(), T0(0, 0.25, 0);
  EXPECT_FALSE(model.set(W0, W0, Eigen::Matrix3d::Identity()));               // no probe
  EXPECT_FALSE(model.set(W0, T0, Eigen::Matrix3d::Constant(kNaN)));           // NaN J
  EXPECT_FALSE(model.set(Eigen::Vector3d::Constant(kNaN), T0, Eigen::Matrix3d::Identity()));
  ASSERT_TRUE(model.set(W0, T0, Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal()));
  Eigen::Vector3d dW = Eigen::Vector3d::Constant(7.0);
  EXPECT_FALSE(model.solve(Eigen::Vector3d(kNaN, 0, 0), Eigen::Vector3d::Zero(), dW));
  EXPECT_FALSE(model.solve(T0, Eigen::Vector3d::Constant(kNaN), dW));
  // A J with no lateral gain: the model cannot move the tip sideways (singular).
  ASSERT_TRUE(model.set(W0, T0, Eigen::Vector3d(0.0, 1.0, -0.25).asDiagonal()));
  EXPECT_FALSE(model.solve(T0 + Eigen::Vector3d(0.001, 0, 0), Eigen::Vector3d::Zero(), dW));
  EXPECT_EQ(dW, Eigen::Vector3d::Constant(7.0));  // untouched on failure
}

// ---------------------------------------------------------------- on a trocar

// A rigid trocar 0.2 m from W: J = diag(-0.25, 1, -0.25); optionally breathing.
class TipControl : public ::testing::Test {
 protected:
  void build(const ControllerConfig& config, const AnchorMotionConfig& breathing = {}) {
    const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
    const Eigen::Vector3d axis = NominalPose::probe_axis_in_base();
    TissueEnvironmentConfig tissue_config;
    tissue_config.probe_length_m = ApolloModel{}.probe_length_m();
    tissue = std::make_shared<TissueEnvironment>(tissue_config);
    TrocarConfig trocar;
    trocar.fulcrum_m = W0 + 0.2 * axis;
    trocar.motion = breathing;
    fulcrum = trocar.fulcrum_m;
    tissue->set_trocar(trocar);
    session = std::make_unique<SimSession>(SimBackendConfig{}, ApolloModel{}, config, tissue);
    ASSERT_EQ(session->enable(), CommandStatus::kAccepted);
    session->run(200);
  }
  Supervisor& sup() { return session->supervisor(); }
  Eigen::Vector3d W() { return sup().last_tick().O_W; }
  Eigen::Vector3d T() { return sup().last_tick().O_T; }
  Eigen::Vector3d lateral(double x, double z) { return sup().insertion_frame().vector_to_base(Eigen::Vector3d(x, 0, z)); }
  TipMoveRequest request_to(const Eigen::Vector3d& offset, TipLaw law) {
    TipMoveRequest request;
    request.O_T_target = T() + offset;
    request.law = law;
    return request;
  }
  std::shared_ptr<TissueEnvironment> tissue;
  std::unique_ptr<SimSession> session;
  Eigen::Vector3d fulcrum = Eigen::Vector3d::Zero();
  const Eigen::Matrix3d lever_arm = Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal();
};

ControllerConfig without_identification() {
  ControllerConfig config;
  config.targeting.identification.enabled = false;
  return config;
}

TEST_F(TipControl, TheRigidProbeOpenLoopKeepsTheDepthThatTheLinearOneLoses) {
  // 8 mm sideways: W travels 32 mm, the probe turns ~9 deg; Eq. 4 loses the
  // depth L (1 - cos theta) ~ 3 mm (the probe slides through the trocar), the
  // rigid model moves W forward to keep it. (Moving W forward brings it nearer
  // the fulcrum, which turns the probe more: a lateral error of its own.)
  const auto error = [&](OpenLoopModel model) {
    ControllerConfig config;
    config.targeting.open_loop_model = model;
    build(config);
    sup().attach_estimator(std::make_shared<FixedEstimator>(lever_arm));
    TipMoveRequest request = request_to(lateral(0.008, 0.0), TipLaw::kOpenLoop);
    request.tolerance_m = 0.2e-3;
    EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
    session->run_until_move_ends(30000);
    const MoveResult& r = sup().move_result();
    EXPECT_EQ(r.outcome, MoveOutcome::kArrived);
    return Eigen::Vector3d(sup().insertion_frame().vector_to_insertion(r.O_T_end - request.O_T_target));
  };
  const Eigen::Vector3d linear = error(OpenLoopModel::kLinear);
  const Eigen::Vector3d rigid = error(OpenLoopModel::kRigidProbe);
  RecordProperty("linear_error_um", std::to_string(linear.norm() * 1e6));
  RecordProperty("rigid_error_um", std::to_string(rigid.norm() * 1e6));
  EXPECT_GT(std::abs(linear.y()), 2.5e-3);
  EXPECT_LT(std::abs(rigid.y()), 0.1 * std::abs(linear.y()));
  EXPECT_LT(rigid.norm(), 0.4 * linear.norm());
  EXPECT_LT(std::hypot(rigid.x(), rigid.z()), 1.0e-3);
}

TEST_F(TipControl, AMoveJRefusesStartsWithABoundedIdentificationMotionThenIsRefusedForGood) {
  ControllerConfig config;
  build(config);
  // A fixed, ill-conditioned J: the motion cannot teach it anything.
  sup().attach_estimator(std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.01, 1.0, -0.25).asDiagonal()));
  const Eigen::Vector3d W_start = W();
  ASSERT_EQ(sup().start_tip_move(request_to(lateral(0.001, 0.0), TipLaw::kClosedLoop)), CommandStatus::kAccepted);
  EXPECT_EQ(sup().mode(), Mode::kAdjustment);
  const Trajectory tr = session->run_until_move_ends(20000);
  const MoveResult& r = sup().move_result();
  EXPECT_EQ(r.outcome, MoveOutcome::kRefused);
  EXPECT_EQ(r.refusal, CommandStatus::kRejectedIllConditioned);
  EXPECT_TRUE(r.identified);
  const IdentificationConfig& id = config.targeting.identification;
  // 3 axes x cycles excursions of pi A / v each, and a hold of one.
  EXPECT_NEAR(r.identification_s, (3 * id.cycles + 1) * EIGEN_PI * id.amplitude_m / id.max_speed_m_s, 2e-3);
  EXPECT_EQ(sup().mode(), Mode::kLocked);
  // Bounded: the set-point within the amplitude and the speed limit, W close to it; every axis excited.
  double max_excursion = 0.0, max_speed = 0.0, max_W = 0.0;
  Eigen::Vector3d reach = Eigen::Vector3d::Zero();
  for (Eigen::Index k = 1; k < tr.size(); ++k) {
    if (tr.move(k) != static_cast<int>(MoveOutcome::kActive)) continue;
    const Eigen::Vector3d excursion = tr.O_W_setpoint.row(k).transpose() - W_start;
    max_excursion = std::max(max_excursion, excursion.norm());
    max_speed = std::max(max_speed, (tr.O_W_setpoint.row(k) - tr.O_W_setpoint.row(k - 1)).norm() / 1e-3);
    max_W = std::max(max_W, (tr.O_W.row(k).transpose() - W_start).norm());
    reach = reach.cwiseMax(sup().insertion_frame().vector_to_insertion(excursion).cwiseAbs());
  }
  EXPECT_LE(max_excursion, id.amplitude_m + 1e-9);
  EXPECT_GT(max_excursion, 0.99 * id.amplitude_m);
  EXPECT_LE(max_speed, id.max_speed_m_s * 1.001);
  EXPECT_LT(max_W, 1.5 * id.amplitude_m);
  EXPECT_GT(reach.minCoeff(), 0.99 * id.amplitude_m);
  EXPECT_NE(sup().mode(), Mode::kFault);
}

TEST_F(TipControl, TheIdentificationMotionTeachesAnOnlineEstimatorAndTheMoveIsMade) {
  build(ControllerConfig{});
  // Broyden from a J that is ill-conditioned laterally: refused without the motion.
  auto broyden = std::make_shared<BroydenEstimator>(Eigen::Vector3d(-0.02, 1.0, -0.02).asDiagonal());
  sup().attach_estimator(broyden);
  TipMoveRequest request = request_to(lateral(0.002, -0.001), TipLaw::kClosedLoop);
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
  EXPECT_TRUE(sup().move_result().identified);
  session->run_until_move_ends(40000);
  const MoveResult& r = sup().move_result();
  EXPECT_EQ(r.outcome, MoveOutcome::kArrived);
  EXPECT_LT(r.tip_error_m, 0.15e-3);
  EXPECT_GT(r.estimator_updates, 5);
  EXPECT_NEAR(broyden->J()(0, 0), -0.25, 0.1);
  EXPECT_NEAR(broyden->J()(2, 2), -0.25, 0.1);
  // With the motion off the same request is refused at once.
  build(without_identification());
  sup().attach_estimator(std::make_shared<BroydenEstimator>(Eigen::Vector3d(-0.02, 1.0, -0.02).asDiagonal()));
  EXPECT_EQ(sup().start_tip_move(request_to(lateral(0.002, -0.001), TipLaw::kClosedLoop)),
            CommandStatus::kRejectedIllConditioned);
  EXPECT_EQ(sup().mode(), Mode::kLocked);
}

TEST_F(TipControl, NoRefusalIsFinalTheEstimatorLearnsFromAPushWhileLocked) {
  build(without_identification());
  auto broyden = std::make_shared<BroydenEstimator>(Eigen::Vector3d(-0.02, 1.0, -0.02).asDiagonal());
  sup().attach_estimator(broyden);
  const TipMoveRequest request = request_to(lateral(0.002, 0.0), TipLaw::kClosedLoop);
  ASSERT_EQ(sup().start_tip_move(request), CommandStatus::kRejectedIllConditioned);
  ASSERT_EQ(sup().mode(), Mode::kLocked);
  const auto updates = broyden->health().updates_applied;
  // The clinician pushes the probe sideways and back while it is LOCKED.
  for (const Eigen::Vector3d& push : {lateral(8.0, 0.0), lateral(-8.0, 0.0), lateral(0.0, 8.0), lateral(0.0, -8.0)}) {
    session->backend().set_external_wrist_force(push);
    session->run(250);
  }
  session->backend().set_external_wrist_force(Eigen::Vector3d::Zero());
  session->run(3000);
  EXPECT_EQ(sup().mode(), Mode::kLocked);
  EXPECT_GT(broyden->health().updates_applied, updates + 5);
  TipMoveRequest again = request;
  again.O_T_target = T() + lateral(0.002, 0.0);
  EXPECT_EQ(sup().start_tip_move(again), CommandStatus::kAccepted);
}

TEST_F(TipControl, AWrongJCannotDriveWAwayTheTravelBoundEndsTheMoveWithItsOwnOutcome) {
  ControllerConfig config = without_identification();
  config.targeting.max_wrist_travel_m = 0.02;
  build(config);
  // The lever arm with the wrong sign: Eq. 18 pushes W the wrong way, for ever.
  sup().attach_estimator(std::make_shared<FixedEstimator>(Eigen::Vector3d(0.25, 1.0, 0.25).asDiagonal()));
  const Eigen::Vector3d W_start = W();
  ASSERT_EQ(sup().start_tip_move(request_to(lateral(0.003, 0.0), TipLaw::kClosedLoop)), CommandStatus::kAccepted);
  session->run_until_move_ends(60000);
  const MoveResult& r = sup().move_result();
  EXPECT_EQ(r.outcome, MoveOutcome::kWristTravelLimit);
  EXPECT_EQ(sup().mode(), Mode::kLocked);
  EXPECT_EQ(sup().fault_cause(), FaultCause::kNone);
  EXPECT_GT(r.wrist_travel_max_m, 0.02);
  EXPECT_LT(r.wrist_travel_max_m, 0.021);
  session->run(3000);  // it holds there
  EXPECT_NE(sup().mode(), Mode::kFault);
  EXPECT_LT((W() - W_start).norm(), 0.025);

  // The open loop: a goal beyond the bound ends the move at once, W unmoved.
  config.targeting.max_wrist_travel_m = 0.005;
  build(config);
  sup().attach_estimator(std::make_shared<FixedEstimator>(lever_arm));
  ASSERT_EQ(sup().start_tip_move(request_to(lateral(0.002, 0.0), TipLaw::kOpenLoop)), CommandStatus::kAccepted);
  session->run_until_move_ends(10000);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kWristTravelLimit);
  EXPECT_LT(sup().move_result().wrist_travel_max_m, 1e-3);
}

// J set by the test at each update: a J re-estimated near the refusal threshold.
class ScriptedJEstimator final : public JacobianEstimator {
 public:
  explicit ScriptedJEstimator(const Eigen::Matrix3d& J)
      : JacobianEstimator("ScriptedJEstimator", J, 1e-4, EstimatorLimits{}), next_(J) {}
  const char* name() const noexcept override { return "scripted-J"; }
  EstimatorStatus update(const Eigen::Vector3d&, const Eigen::Vector3d&) noexcept override {
    J_ = next_;
    return finish(EstimatorStatus::kUpdated);
  }
  std::unique_ptr<JacobianEstimator> clone() const override { return std::make_unique<ScriptedJEstimator>(*this); }
  void set_next(const Eigen::Matrix3d& J) { next_ = J; }

 private:
  Eigen::Matrix3d next_;
};

TEST_F(TipControl, TheOpenLoopsGoalIsHeldToTheStepLimitEvenWithinTheTravelBound) {
  // The open loop trusts J alone: a goal re-solved beyond max_wrist_step_m ends the move
  // (kWristTravelLimit), although the travel bound, 25 % above it, would let W go on.
  ControllerConfig config = without_identification();
  config.targeting.max_wrist_step_m = 0.01;
  config.targeting.max_wrist_travel_m = 0.0125;
  build(config);
  auto estimator = std::make_shared<ScriptedJEstimator>(lever_arm);
  sup().attach_estimator(estimator);
  ASSERT_EQ(sup().start_tip_move(request_to(lateral(0.002, 0.0), TipLaw::kOpenLoop)), CommandStatus::kAccepted);
  session->run(100);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kActive);
  estimator->set_next(Eigen::Vector3d(-0.17, 1.0, -0.25).asDiagonal());  // the goal: 2 mm / 0.17 = 11.8 mm
  session->run(100);
  EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kWristTravelLimit);
  EXPECT_LT(sup().move_result().wrist_travel_max_m, 0.01);
  EXPECT_EQ(sup().fault_cause(), FaultCause::kNone);
}

TEST_F(TipControl, AClosedLoopMoveGoesOnWhileJStaysAboveTheHysteresisAndStopsBelowIt) {
  // J's z lever arm re-estimated at 0.9 and then 0.7 x min_singular_value during
  // a move along x: the first goes on (0.9 >= closed_loop_singular_value_ratio 0.8),
  // the second ends it ILL_CONDITIONED; with the ratio 1 the first ends it, and
  // so does it the open loop's (which trusts J alone: no hysteresis).
  const auto outcome_after = [&](double ratio, double z_lever_arm, TipLaw law = TipLaw::kClosedLoop) {
    ControllerConfig config = without_identification();
    config.targeting.closed_loop_singular_value_ratio = ratio;
    build(config);
    auto estimator = std::make_shared<ScriptedJEstimator>(lever_arm);
    sup().attach_estimator(estimator);
    EXPECT_EQ(sup().start_tip_move(request_to(lateral(0.003, 0.0), law)), CommandStatus::kAccepted);
    session->run(200);
    EXPECT_EQ(sup().move_result().outcome, MoveOutcome::kActive);
    estimator->set_next(Eigen::Vector3d(-0.25, 1.0, -z_lever_arm).asDiagonal());
    session->run(100);  // 10 estimator updates
    EXPECT_NE(sup().mode(), Mode::kFault);
    return sup().move_result().outcome;
  };
  const double threshold = TargetingConfig{}.min_singular_value;
  EXPECT_DOUBLE_EQ(TargetingConfig{}.closed_loop_singular_value_ratio, 0.2);
  EXPECT_EQ(outcome_after(0.8, 0.9 * threshold), MoveOutcome::kActive);
  EXPECT_EQ(outcome_after(0.8, 0.7 * threshold), MoveOutcome::kIllConditioned);
  EXPECT_EQ(outcome_after(1.0, 0.9 * threshold), MoveOutcome::kIllConditioned);
  EXPECT_EQ(outcome_after(0.8, 1.1 * threshold, TipLaw::kOpenLoop), MoveOutcome::kActive);
  EXPECT_EQ(outcome_after(0.8, 0.9 * threshold, TipLaw::kOpenLoop), MoveOutcome::kIllConditioned);
  // A NaN J is no J: it ends the move whatever the ratio.
  EXPECT_EQ(outcome_after(0.8, kNaN), MoveOutcome::kIllConditioned);
  // The start still needs the threshold itself.
  build(without_identification());
  sup().attach_estimator(std::make_shared<FixedEstimator>(Eigen::Vector3d(-0.25, 1.0, -0.9 * threshold).asDiagonal()));
  EXPECT_EQ(sup().start_tip_move(request_to(lateral(0.003, 0.0), TipLaw::kClosedLoop)),
            CommandStatus::kRejectedIllConditioned);
}

// J fixed at the trocar's lever arm, and the tissue's motion known exactly:
// what the closed loop does with a perfect estimate of d (the truth of the
// breathing trocar: the tip moves by L / |F - W| = 1.25 x the fulcrum).
class TruthEstimator final : public JacobianEstimator {
 public:
  TruthEstimator(const Eigen::Matrix3d& J, SimSession& session, const AnchorMotionConfig& motion, bool modelled)
      : JacobianEstimator("TruthEstimator", J, 1e-4, EstimatorLimits{}),
        session_(session),
        motion_(motion),
        modelled_(modelled) {}
  const char* name() const noexcept override { return "truth"; }
  EstimatorStatus update(const Eigen::Vector3d&, const Eigen::Vector3d&) noexcept override {
    return finish(EstimatorStatus::kUpdated);
  }
  std::unique_ptr<JacobianEstimator> clone() const override { return std::make_unique<TruthEstimator>(*this); }
  TissueMotionEstimate tissue_motion() const noexcept override {
    TissueMotionEstimate d;
    if (!modelled_) return d;
    const InsertionFrame& frame = session_.supervisor().insertion_frame();
    const double t = session_.time_s(), w = 2 * EIGEN_PI * motion_.frequency_hz;
    const Eigen::Vector3d O_d = 1.25 * motion_.amplitude_m * std::sin(w * t + motion_.phase_rad);
    const Eigen::Vector3d O_v = 1.25 * motion_.amplitude_m * w * std::cos(w * t + motion_.phase_rad);
    d.modelled = true;
    d.I_displacement_m = d.I_breathing_m = frame.vector_to_insertion(O_d);
    d.I_velocity_m_s = frame.vector_to_insertion(O_v);
    d.breathing_frequency_hz = motion_.frequency_hz;
    return d;
  }

 private:
  SimSession& session_;
  AnchorMotionConfig motion_;
  bool modelled_;
};

struct Hold {
  double base_max_m = 0.0;    // |T_true - target| over the last hold_s
  double tissue_max_m = 0.0;  // |T_true - (target + d(t) - d(t_start))|
  MoveOutcome outcome = MoveOutcome::kNone;
};

class BreathingTrocar : public TipControl {
 protected:
  Hold hold(bool feedforward, bool modelled, TargetFrame frame) {
    ControllerConfig config;
    config.targeting.tissue_feedforward = feedforward;
    config.targeting.dwell_s = 5.0;  // hold 5 s within tolerance to arrive
    build(config, breathing());
    sup().attach_estimator(std::make_shared<TruthEstimator>(lever_arm, *session, breathing(), modelled));
    session->run(100);
    TipMoveRequest request = request_to(lateral(0.002, 0.0), TipLaw::kClosedLoop);
    request.tolerance_m = 1e-3;
    request.timeout_s = 30.0;
    request.target_frame = frame;
    const Eigen::Vector3d fulcrum_start = fulcrum + motion_offset(breathing(), session->time_s());
    EXPECT_EQ(sup().start_tip_move(request), CommandStatus::kAccepted);
    const Trajectory tr = session->run_until_move_ends(40000);
    Hold h;
    h.outcome = sup().move_result().outcome;
    for (Eigen::Index k = tr.size() - 4000; k < tr.size(); ++k) {
      const Eigen::Vector3d T_true = tr.O_T_true.row(k).transpose();
      const Eigen::Vector3d moved = 1.25 * (fulcrum + motion_offset(breathing(), tr.t_s(k)) -
                                            fulcrum_start);
      h.base_max_m = std::max(h.base_max_m, (T_true - request.O_T_target).norm());
      h.tissue_max_m = std::max(h.tissue_max_m, (T_true - request.O_T_target - moved).norm());
    }
    return h;
  }
  AnchorMotionConfig breathing() {
    AnchorMotionConfig motion;
    // 1 mm lateral at the fulcrum (1.25 mm at the tip), 0.3 Hz.
    motion.amplitude_m = 1e-3 * NominalPose::probe_axis_in_base().unitOrthogonal();
    motion.frequency_hz = 0.3;
    return motion;
  }
};

TEST_F(BreathingTrocar, FeedingTheTissueMotionForwardHoldsABaseFrameTargetCloser) {
  const Hold feedback = hold(false, true, TargetFrame::kBase);
  const Hold feedforward = hold(true, true, TargetFrame::kBase);
  const Hold unmodelled = hold(true, false, TargetFrame::kBase);  // modelled = false: plain feedback
  EXPECT_EQ(feedforward.outcome, MoveOutcome::kArrived);
  EXPECT_LT(feedforward.base_max_m, 0.7 * feedback.base_max_m);
  EXPECT_NEAR(unmodelled.base_max_m, feedback.base_max_m, 0.02e-3);
  RecordProperty("base_max_um_feedback", std::to_string(feedback.base_max_m * 1e6));
  RecordProperty("base_max_um_feedforward", std::to_string(feedforward.base_max_m * 1e6));
}

TEST_F(BreathingTrocar, ATissueAttachedTargetIsFollowedAsTheTissueMoves) {
  const Hold base = hold(true, true, TargetFrame::kBase);
  const Hold attached = hold(true, true, TargetFrame::kTissue);
  const Hold unmodelled = hold(true, false, TargetFrame::kTissue);  // no d: a fixed target
  EXPECT_EQ(attached.outcome, MoveOutcome::kArrived);
  // Each holds its own kind of target; the breathing at the tip is 1.25 mm.
  EXPECT_LT(attached.tissue_max_m, 0.5 * attached.base_max_m);
  EXPECT_LT(base.base_max_m, 0.5 * base.tissue_max_m);
  EXPECT_GT(attached.base_max_m, 1.0e-3);
  EXPECT_NEAR(unmodelled.base_max_m, base.base_max_m, 0.3e-3);
}

}  // namespace
}  // namespace freewrist
