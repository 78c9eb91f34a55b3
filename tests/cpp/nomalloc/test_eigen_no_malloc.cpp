// With EIGEN_RUNTIME_NO_MALLOC (this executable and its copy of the library
// are compiled with it, assertions on): the tick in every mode, with the
// tissue simulator, the estimator and tip moves, the tick through the CiA 402
// stack (backend, bus, simulated drives), and every estimator's update, run
// between set_is_malloc_allowed(false) and (true). An Eigen heap
// allocation inside aborts (the first test shows that the check bites).
#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/estimation/estimation.hpp"
#include "freewrist/sim/cia402_session.hpp"
#include "freewrist/sim/sim_backend.hpp"
#include "freewrist/sim/tissue.hpp"

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "this test must be compiled with EIGEN_RUNTIME_NO_MALLOC (tests/cpp/nomalloc/CMakeLists.txt)"
#endif
#ifdef NDEBUG
#error "Eigen's no-malloc check is an assertion: this test needs NDEBUG undefined"
#endif

namespace freewrist {
namespace {

/// Eigen may not allocate on the heap while a guard is alive.
class NoEigenMalloc {
 public:
  NoEigenMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoEigenMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
  NoEigenMalloc(const NoEigenMalloc&) = delete;
  NoEigenMalloc& operator=(const NoEigenMalloc&) = delete;
};

TEST(EigenNoMallocDeathTest, TheCheckBitesOnADynamicMatrix) {
  EXPECT_DEATH(
      {
        NoEigenMalloc guard;
        Eigen::MatrixXd m(16, 16);
        m.setZero();
      },
      "heap allocation is forbidden");
  Eigen::MatrixXd fine(16, 16);  // allowed again
  fine.setZero();
  EXPECT_EQ(fine.sum(), 0.0);
}

TEST(EigenNoMalloc, TicksInEveryModeWithTissueEstimatorAndTipMoves) {
  const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
  const Eigen::Vector3d u = NominalPose::probe_axis_in_base();
  auto tissue = std::make_shared<TissueEnvironment>(TissueEnvironmentConfig{});
  for (double depth : {0.18, 0.22}) {
    RingConfig ring;
    ring.name = depth < 0.2 ? "front" : "back";
    ring.anchor.rest_point_m = W0 + depth * u;
    ring.anchor.creep.time_constant_s = 20.0;
    ring.anchor.creep.fraction = 0.5;
    ring.law.stiffness_n_m = Eigen::Vector3d(400.0, 0.0, 300.0).asDiagonal();
    tissue->add_ring(ring);
  }
  ShaftFrictionConfig friction;
  friction.coulomb_n = 0.5;
  tissue->set_friction(friction);
  SimBackend backend{SimBackendConfig{}, tissue};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  BroydenEstimator broyden(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal());
  supervisor.attach_estimator(&broyden);
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  int k = 0;
  const auto run = [&](int ticks) {
    NoEigenMalloc guard;
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(1000);  // LOCKED
  for (TipLaw law : {TipLaw::kOpenLoop, TipLaw::kClosedLoop}) {
    TipMoveRequest request;
    request.O_T_target = supervisor.last_tick().O_T + Eigen::Vector3d(0.0, 0.001, 0.0);
    request.law = law;
    request.timeout_s = 2.0;
    ASSERT_EQ(supervisor.start_tip_move(request), CommandStatus::kAccepted) << to_string(law);
    run(1500);  // ADJUSTMENT toward the tip target, then LOCKED where it ended
  }
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, -5.0));
  run(1000);  // LOCKED, pushed
  ASSERT_EQ(supervisor.request_mode(Mode::kFree), CommandStatus::kAccepted);
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 1.5, 0.0));
  run(1000);  // FREE, pushed: the estimator sees motion
  backend.set_external_wrist_force(Eigen::Vector3d::Zero());
  ASSERT_EQ(supervisor.request_mode(Mode::kAdjustment), CommandStatus::kAccepted);
  ASSERT_EQ(supervisor.set_wrist_goal(supervisor.last_tick().O_W + Eigen::Vector3d(0.0, 0.005, 0.0)),
            CommandStatus::kAccepted);
  run(1000);  // ADJUSTMENT
  supervisor.tick(k * 1e-3);  // a clock going backwards: FAULT, and the safe output
  run(100);
  EXPECT_EQ(supervisor.mode(), Mode::kFault);
  EXPECT_GT(supervisor.estimator_updates(), 0u);
}

TEST(EigenNoMalloc, TicksThroughTheCia402StackOnItsSimulatedDrives) {
  Cia402SimSession session;
  BroydenEstimator broyden(Eigen::Vector3d(-0.3, 1.0, -0.3).asDiagonal());
  session.supervisor().attach_estimator(&broyden);
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
  {
    NoEigenMalloc guard;
    for (int i = 0; i < 500; ++i) session.tick();  // LOCKED
  }
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  session.rig().physics().set_external_wrist_force(Eigen::Vector3d(0.0, 1.5, 0.0));
  {
    NoEigenMalloc guard;
    for (int i = 0; i < 500; ++i) session.tick();  // FREE, pushed
  }
  EXPECT_EQ(session.supervisor().mode(), Mode::kFree);
  EXPECT_GT(session.supervisor().estimator_updates(), 0u);  // the push moved W: the estimator ran
}

TEST(EigenNoMalloc, EveryEstimatorUpdate) {
  const Eigen::Matrix3d J0 = Eigen::Vector3d(-0.15, 1.0, -0.15).asDiagonal();
  std::vector<std::unique_ptr<JacobianEstimator>> all;
  all.push_back(std::make_unique<FixedEstimator>(J0));
  all.push_back(std::make_unique<AdaptiveLeverArmEstimator>(J0));
  all.push_back(std::make_unique<AdaptiveLeverArmEstimator>(J0, 0.6, 1e-4, 25));
  all.push_back(std::make_unique<BroydenEstimator>(J0, 1.0));
  all.push_back(std::make_unique<RlsEstimator>(J0));
  all.push_back(std::make_unique<KalmanEstimator>(J0));
  all.push_back(std::make_unique<LeakyBroydenEstimator>(J0, 1.0, 1e-3));
  all.push_back(std::make_unique<FulcrumEstimator>(J0, 50));
  all.push_back(std::make_unique<TissueMotionEstimator>(J0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::mt19937 rng(3);
  std::normal_distribution<double> step(0.0, 1e-3);
  Eigen::Matrix3d J_true;
  J_true << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
  std::vector<Eigen::Vector3d> dW(5000), W(5000);
  Eigen::Vector3d w = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < dW.size(); ++i) {
    dW[i] = Eigen::Vector3d(step(rng), step(rng), step(rng));
    if (i % 11 == 3) dW[i].setZero();
    if (i % 13 == 5) dW[i].x() = nan;
    if (i % 17 == 7) dW[i].z() = 1e300;
    w += dW[i].allFinite() && dW[i].norm() < 1.0 ? dW[i] : Eigen::Vector3d::Zero();
    W[i] = w;
  }
  for (auto& e : all) {
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    {
      NoEigenMalloc guard;
      for (std::size_t i = 0; i < dW.size(); ++i) {
        e->update(dW[i], J_true * dW[i]);
        sum += e->safe_inverse();
      }
      e->begin_sequence();
      for (std::size_t i = 0; i < W.size(); ++i)
        e->update_absolute(W[i], J_true * W[i] + Eigen::Vector3d(0.0, 0.25, 0.0));
      const EstimatorHealth h = e->health();
      sum(0, 0) += static_cast<double>(h.updates_applied);
    }
    EXPECT_TRUE(e->J().allFinite()) << e->name();
    EXPECT_TRUE(std::isfinite(sum(0, 0))) << e->name();
  }
}

}  // namespace
}  // namespace freewrist
