// The simulated clinician's hand: W follows the hand in FREE mode.
#include <gtest/gtest.h>

#include <memory>

#include "freewrist/sim/sim_session.hpp"
#include "freewrist/sim/hand_guide.hpp"

namespace freewrist {
namespace {

TEST(HandGuidedEnvironment, InterpolatesAndHoldsTheEnds) {
  PathRows path(3, 3);
  path << 0, 0, 0, 1, 0, 0, 1, 2, 0;
  HandGuidedEnvironment hand(std::make_shared<FreeSpaceEnvironment>(Eigen::Vector3d::UnitX()), path, 1.0, 0.5);
  EXPECT_EQ(hand.hand_target(0.0), Eigen::Vector3d(0, 0, 0));
  EXPECT_TRUE(hand.hand_target(1.25).isApprox(Eigen::Vector3d(0.5, 0, 0)));
  EXPECT_TRUE(hand.hand_target(1.75).isApprox(Eigen::Vector3d(1, 1, 0)));
  EXPECT_EQ(hand.hand_target(9.0), Eigen::Vector3d(1, 2, 0));
  EXPECT_DOUBLE_EQ(hand.path_end_s(), 2.0);
  EXPECT_THROW(HandGuidedEnvironment(nullptr, path, 0, 0.1), ConfigError);
  EXPECT_THROW(HandGuidedEnvironment(hand.inner(), PathRows(0, 3), 0, 0.1), ConfigError);
  EXPECT_THROW(HandGuidedEnvironment(hand.inner(), path, 0, 0.0), ConfigError);
  HandGrip bad;
  bad.stiffness_n_m = -1;
  EXPECT_THROW(HandGuidedEnvironment(hand.inner(), path, 0, 0.1, bad), ConfigError);
}

TEST(HandGuidedEnvironment, ForceIsBoundedAndAddsToTheInnerOne) {
  PathRows path(1, 3);
  path << 1.0, 0, 0;  // far away: the hand pulls at its limit
  HandGrip grip;
  grip.max_force_n = 7.0;
  auto spring = std::make_shared<WristSpringEnvironment>(Eigen::Vector3d::UnitX(), Eigen::Vector3d(0, 0, 1),
                                                         100.0 * Eigen::Matrix3d::Identity());
  HandGuidedEnvironment hand(spring, path, 0.0, 0.01, grip);
  EnvironmentSample sample;
  EXPECT_EQ(hand.evaluate(0.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), sample), EnvironmentStatus::kOk);
  EXPECT_NEAR(hand.last_hand_force().norm(), 7.0, 1e-12);
  EXPECT_TRUE(sample.O_force_on_wrist_n.isApprox(Eigen::Vector3d(7.0, 0, 100.0)));
  // A hand that lets go at the end of its path: only the inner force remains.
  grip.release_at_end = true;
  HandGuidedEnvironment letting_go(spring, path, 0.0, 0.01, grip);
  EXPECT_EQ(letting_go.evaluate(0.5, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), sample), EnvironmentStatus::kOk);
  EXPECT_EQ(letting_go.last_hand_force(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(sample.O_force_on_wrist_n.isApprox(Eigen::Vector3d(0, 0, 100.0)));
}

TEST(HandGuidedEnvironment, InFreeModeWFollowsTheHand) {
  const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
  const int n = 3001;  // 3 s, 1 ms rows: a 20 mm lateral move in 2 s, then hold
  PathRows path(n, 3);
  for (int k = 0; k < n; ++k) {
    const double s = std::min(1.0, k / 2000.0);
    path.row(k) = (W0 + Eigen::Vector3d(0, 0.02, 0) * (10 * s * s * s - 15 * s * s * s * s + 6 * s * s * s * s * s))
                      .transpose();
  }
  auto hand = std::make_shared<HandGuidedEnvironment>(
      std::make_shared<FreeSpaceEnvironment>(NominalPose::probe_axis_in_base()), path, 0.0, 1e-3);
  SimSession session(SimBackendConfig{}, ApolloModel{}, ControllerConfig{}, hand);
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Trajectory tr = session.run(4000);
  double worst = 0.0;
  for (Eigen::Index k = 0; k < tr.size(); ++k)
    worst = std::max(worst, (tr.O_W_true.row(k).transpose() - hand->hand_target(tr.t_s(k))).norm());
  EXPECT_LT(worst, 3e-3);  // the grip is compliant: millimetres of lag, no more
  EXPECT_LT((session.backend().true_wrist_position() - (W0 + Eigen::Vector3d(0, 0.02, 0))).norm(), 1e-3);
  EXPECT_TRUE((tr.mode.array() == static_cast<int>(Mode::kFree)).all());
}

}  // namespace
}  // namespace freewrist
