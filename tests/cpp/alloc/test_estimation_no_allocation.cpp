// Every estimator's update allocates nothing: counted over 20,000 calls of
// every kind (good steps, skips, NaN, Inf, 1e300, crafted reverts, absolute
// samples), plus the queries a controller makes (J, safe_inverse, health,
// tissue_motion) and
// the batch reconstruction into a preallocated result.
#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "alloc/alloc_counter.hpp"
#include "freewrist/estimation/estimation.hpp"

namespace freewrist {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

struct Step {
  Vector3d dW, dT;
};

/// Inputs prepared before counting (the vector itself allocates).
std::vector<Step> mixed_steps(int n) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Matrix3d J_true;
  J_true << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
  std::mt19937 rng(17);
  std::normal_distribution<double> normal(0.0, 1e-3);
  std::vector<Step> steps(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    Vector3d dW(normal(rng), normal(rng), normal(rng));
    Vector3d dT = J_true * dW;
    switch (k % 13) {
      case 3: dW.setZero(); break;
      case 5: dW *= 1e-3; break;  // below r_eps
      case 7: dW.x() = nan; break;
      case 8: dT.y() = inf; break;
      case 9: dW.z() = 1e300; break;
      case 11: dT.setZero(); break;  // with alpha = 1: a singular candidate, reverted
      default: break;
    }
    steps[static_cast<std::size_t>(k)] = {dW, dT};
  }
  return steps;
}

std::vector<std::unique_ptr<JacobianEstimator>> every_estimator() {
  const Matrix3d J0 = Vector3d(-0.15, 1.0, -0.15).asDiagonal();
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
  return all;
}

TEST(EstimationNoAllocation, EveryUpdateOfEveryEstimatorAllocatesNothing) {
  const std::vector<Step> steps = mixed_steps(20000);
  auto estimators = every_estimator();
  for (auto& estimator : estimators) {
    EstimatorHealth health;
    TissueMotionEstimate motion;
    Matrix3d inverse = Matrix3d::Zero();
    std::size_t allocations = 0;
    {
      testing::AllocationCounter counter;
      for (const Step& s : steps) {
        estimator->update(s.dW, s.dT);
        inverse += estimator->safe_inverse();
        health = estimator->health();
        motion = estimator->tissue_motion();
      }
      allocations = counter.allocations();
    }
    EXPECT_EQ(allocations, 0u) << estimator->name();
    EXPECT_TRUE(estimator->J().allFinite()) << estimator->name();
    EXPECT_TRUE(inverse.allFinite()) << estimator->name();
    EXPECT_TRUE(motion.I_displacement_m.allFinite()) << estimator->name();
    // The mix really exercised the paths (so the count covers them).
    EXPECT_GT(health.skipped, 0u) << estimator->name();
    EXPECT_GT(health.rejected, 0u) << estimator->name();
    if (estimator->name() != std::string("fixed")) {
      EXPECT_GT(health.updates_applied, 1000u) << estimator->name();
    }
  }
  // The crafted reverts did happen for the alpha = 1 Broyden estimators.
  EXPECT_GT(estimators[3]->health().reverted, 0u);
}

TEST(EstimationNoAllocation, AbsoluteSamplesAllocateNothing) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  const Vector3d pivot(0.0, 0.2, 0.0);
  std::vector<Vector3d> W(5000), T(5000);
  for (std::size_t k = 0; k < W.size(); ++k) {
    W[k] = Vector3d(u(rng), 0.2 * u(rng), u(rng));
    T[k] = W[k] + 0.25 * (pivot - W[k]).normalized();
    if (k % 97 == 5) T[k].x() = std::numeric_limits<double>::quiet_NaN();
  }
  auto estimators = every_estimator();
  for (auto& estimator : estimators) {
    std::size_t allocations = 0;
    {
      testing::AllocationCounter counter;
      estimator->begin_sequence();
      for (std::size_t k = 0; k < W.size(); ++k) estimator->update_absolute(W[k], T[k]);
      estimator->reset();
      for (std::size_t k = 0; k < W.size(); ++k) estimator->update_absolute(W[k], T[k]);
      allocations = counter.allocations();
    }
    EXPECT_EQ(allocations, 0u) << estimator->name();
    EXPECT_GT(estimator->health().rejected, 0u) << estimator->name();
  }
  auto* fulcrum = dynamic_cast<FulcrumEstimator*>(estimators[7].get());
  ASSERT_NE(fulcrum, nullptr);
  EXPECT_TRUE(fulcrum->has_pivot());
  EXPECT_LT((fulcrum->pivot() - pivot).norm(), 1e-9);
}

TEST(EstimationNoAllocation, ReconstructionIntoAPreallocatedResult) {
  const int n = 3000;
  MatrixX3dRowMajor W(n, 3), T(n, 3);
  std::mt19937 rng(29);
  std::normal_distribution<double> normal(0.0, 1e-3);
  Vector3d w = Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    w += Vector3d(normal(rng), normal(rng), normal(rng));
    W.row(k) = w.transpose();
    T.row(k) = (Vector3d(-0.2 * w.x(), w.y() + 0.25, -0.3 * w.z())).transpose();
  }
  BroydenEstimator broyden(Vector3d(-0.15, 1.0, -0.15).asDiagonal());
  Reconstruction out;
  reconstruct_into(broyden, W, T, out);  // sizes the result (allocates once)
  std::size_t allocations = 0;
  {
    testing::AllocationCounter counter;
    for (int repeat = 0; repeat < 3; ++repeat) reconstruct_into(broyden, W, T, out);
    allocations = counter.allocations();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_LT(out.statistics.mean_m, 1e-3);
}

}  // namespace
}  // namespace freewrist
