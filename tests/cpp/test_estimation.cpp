// Estimators of J: the updates against hand computations, convergence on
// synthetic data, bad input, configuration errors, the revert guard, the
// safe inverse, the insertion frame, the fulcrum fit and the reconstruction.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "expect_config_error.hpp"
#include "freewrist/estimation/estimation.hpp"
#include "freewrist/kinematics/insertion_frame.hpp"
#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

Matrix3d paper_J_init() { return Vector3d(-0.15, 1.0, -0.15).asDiagonal(); }

Matrix3d coupled_J() {
  Matrix3d J;
  J << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
  return J;
}

/// A random step of 0.2 to 3 mm in a random direction.
Vector3d random_step(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> length(2e-4, 3e-3);
  Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized() * length(rng);
}

using Factory = std::function<std::unique_ptr<JacobianEstimator>(const Matrix3d&)>;

std::vector<std::pair<std::string, Factory>> all_estimators() {
  return {
      {"fixed", [](const Matrix3d& J0) { return std::make_unique<FixedEstimator>(J0); }},
      {"alam", [](const Matrix3d& J0) { return std::make_unique<AdaptiveLeverArmEstimator>(J0); }},
      {"alam-window", [](const Matrix3d& J0) { return std::make_unique<AdaptiveLeverArmEstimator>(J0, 0.6, 1e-4, 8); }},
      {"broyden", [](const Matrix3d& J0) { return std::make_unique<BroydenEstimator>(J0); }},
      {"rls", [](const Matrix3d& J0) { return std::make_unique<RlsEstimator>(J0); }},
      {"kalman", [](const Matrix3d& J0) { return std::make_unique<KalmanEstimator>(J0); }},
      {"leaky-broyden", [](const Matrix3d& J0) { return std::make_unique<LeakyBroydenEstimator>(J0); }},
      {"fulcrum", [](const Matrix3d& J0) { return std::make_unique<FulcrumEstimator>(J0); }},
      {"tissue-motion", [](const Matrix3d& J0) { return std::make_unique<TissueMotionEstimator>(J0); }},
  };
}

// ------------------------------------------------------------------ the updates themselves

TEST(Broyden, OneStepByHand) {
  BroydenEstimator broyden(paper_J_init(), 0.5, 1e-4);
  // dW along x, the tip moves -0.2 mm: J_xx += 0.5 (-2e-4 - (-0.15)(1e-3)) / 1e-3 = -0.025.
  EXPECT_EQ(broyden.update(Vector3d(1e-3, 0, 0), Vector3d(-2e-4, 0, 0)), EstimatorStatus::kUpdated);
  Matrix3d expected = paper_J_init();
  expected(0, 0) = -0.175;
  EXPECT_LT((broyden.J() - expected).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_NEAR(broyden.health().last_innovation_m, 5e-5, 1e-18);
}

TEST(Broyden, AlphaOneMeetsTheSecantCondition) {
  BroydenEstimator broyden(paper_J_init(), 1.0, 1e-4);
  const Vector3d dW(1e-3, -2e-3, 5e-4), dT(-3e-4, -2e-3, 1e-4);
  ASSERT_EQ(broyden.update(dW, dT), EstimatorStatus::kUpdated);
  EXPECT_LT((broyden.J() * dW - dT).norm(), 1e-17);
  // Directions orthogonal to dW are untouched.
  const Vector3d orthogonal = dW.cross(Vector3d(0, 0, 1));
  EXPECT_LT((broyden.J() * orthogonal - paper_J_init() * orthogonal).norm(), 1e-17);
}

TEST(Alam, OneStepIsAlgorithmOne) {
  AdaptiveLeverArmEstimator alam(paper_J_init(), 0.6, 1e-4);
  const Vector3d dW(1e-3, 2e-3, -5e-4), dT(-3e-4, 2e-3, 1e-4);
  ASSERT_EQ(alam.update(dW, dT), EstimatorStatus::kUpdated);
  EXPECT_DOUBLE_EQ(alam.J()(0, 0), 0.4 * -0.15 + 0.6 * (-3e-4 / 1e-3));
  EXPECT_DOUBLE_EQ(alam.J()(2, 2), 0.4 * -0.15 + 0.6 * (1e-4 / -5e-4));
  EXPECT_EQ(alam.J()(1, 1), 1.0);
  EXPECT_EQ(alam.J()(0, 1), 0.0);
}

TEST(Alam, GuardsEachLateralAxis) {
  AdaptiveLeverArmEstimator alam(paper_J_init(), 0.6, 1e-4, 1, 1e-5);
  // |dW| = 1 mm but dW_z = 1e-9: z keeps its value, x is updated.
  ASSERT_EQ(alam.update(Vector3d(1e-3, 0, 1e-9), Vector3d(-2e-4, 0, 5e-6)), EstimatorStatus::kUpdated);
  EXPECT_DOUBLE_EQ(alam.J()(0, 0), 0.4 * -0.15 + 0.6 * -0.2);
  EXPECT_EQ(alam.J()(2, 2), -0.15);
  // Pure axial motion: no lateral information at all.
  EXPECT_EQ(alam.update(Vector3d(0, 1e-3, 0), Vector3d(0, 1e-3, 0)), EstimatorStatus::kSkipped);
  // Without the guard (axis_eps = 0) a zero component is a division by zero: reverted, J finite.
  AdaptiveLeverArmEstimator unguarded(paper_J_init(), 0.6, 1e-4, 1, 0.0);
  EXPECT_EQ(unguarded.update(Vector3d(1e-3, 0, 0), Vector3d(-2e-4, 0, 1e-6)), EstimatorStatus::kReverted);
  EXPECT_EQ(unguarded.J(), paper_J_init());
}

TEST(Alam, WindowIsLeastSquaresOverTheLastSamples) {
  AdaptiveLeverArmEstimator alam(paper_J_init(), 1.0, 1e-4, 3, 1e-5);  // lam = 1: J = J_inst
  const Vector3d w1(1e-3, 0, 1e-3), w2(2e-3, 0, -1e-3), w3(-1e-3, 0, 2e-3), w4(3e-3, 0, 1e-3);
  const double tx[] = {-2e-4, -5e-4, 3e-4, -6e-4}, tz[] = {-3e-4, 4e-4, -5e-4, -1e-4};
  const Vector3d w[] = {w1, w2, w3, w4};
  for (int k = 0; k < 4; ++k) ASSERT_EQ(alam.update(w[k], Vector3d(tx[k], 0, tz[k])), EstimatorStatus::kUpdated);
  // Window of 3: samples 2..4.
  double sxy = 0, sxx = 0, szy = 0, szz = 0;
  for (int k = 1; k < 4; ++k) {
    sxy += w[k].x() * tx[k];
    sxx += w[k].x() * w[k].x();
    szy += w[k].z() * tz[k];
    szz += w[k].z() * w[k].z();
  }
  EXPECT_NEAR(alam.J()(0, 0), sxy / sxx, 1e-15);
  EXPECT_NEAR(alam.J()(2, 2), szy / szz, 1e-15);
  EXPECT_EQ(alam.window_fill(), 3);
}

// ------------------------------------------------------------------ convergence on synthetic data

TEST(Convergence, BroydenRlsKalmanFindAConstantCoupledJ) {
  const Matrix3d J_true = coupled_J();
  std::vector<std::unique_ptr<JacobianEstimator>> estimators;
  estimators.push_back(std::make_unique<BroydenEstimator>(paper_J_init()));
  estimators.push_back(std::make_unique<RlsEstimator>(paper_J_init()));
  estimators.push_back(std::make_unique<KalmanEstimator>(paper_J_init()));
  estimators.push_back(std::make_unique<LeakyBroydenEstimator>(paper_J_init(), 0.5, 0.0));
  for (auto& estimator : estimators) {
    std::mt19937 rng(42);
    for (int k = 0; k < 2000; ++k) {
      const Vector3d dW = random_step(rng);
      estimator->update(dW, J_true * dW);
    }
    EXPECT_LT((estimator->J() - J_true).norm(), 1e-8) << estimator->name();
  }
}

TEST(Convergence, AlamRecoversADiagonalJButCannotRepresentCoupling) {
  const Matrix3d J_diag = Vector3d(-0.25, 1.0, -0.4).asDiagonal();
  AdaptiveLeverArmEstimator on_diagonal(paper_J_init());
  AdaptiveLeverArmEstimator on_coupled(paper_J_init());
  BroydenEstimator broyden_on_coupled(paper_J_init());
  std::mt19937 rng(7);
  for (int k = 0; k < 2000; ++k) {
    const Vector3d dW = random_step(rng);
    on_diagonal.update(dW, J_diag * dW);
    on_coupled.update(dW, coupled_J() * dW);
    broyden_on_coupled.update(dW, coupled_J() * dW);
  }
  EXPECT_LT((on_diagonal.J() - J_diag).norm(), 1e-10);
  // Coupled truth: ALAM stays diagonal, so its error is at least the off-diagonal part.
  Matrix3d off_diagonal = coupled_J();
  off_diagonal.diagonal().setZero();
  const Matrix3d alam_off = on_coupled.J() - Matrix3d(on_coupled.J().diagonal().asDiagonal());
  EXPECT_EQ(alam_off.norm(), 0.0);
  EXPECT_GE((on_coupled.J() - coupled_J()).norm(), off_diagonal.norm() - 1e-12);
  EXPECT_LT((broyden_on_coupled.J() - coupled_J()).norm(), 1e-8);
}

TEST(Convergence, TrackASlowlyRotatingJ) {
  // J(t) = R(t) J_lever R(t)^T, rotating about the probe axis at 0.2 rad/s (a
  // drifting anisotropic orifice), plus a slow growth of the coupling.
  const Matrix3d J_lever = Vector3d(-0.2, 1.0, -0.4).asDiagonal();
  auto truth = [&](double t) {
    const Matrix3d R = Eigen::AngleAxisd(0.2 * t, Vector3d::UnitY()).toRotationMatrix();
    return Matrix3d(R * J_lever * R.transpose());
  };
  BroydenEstimator broyden(paper_J_init());
  RlsEstimator rls(paper_J_init(), 0.9);
  KalmanEstimator kalman(paper_J_init(), 1e-5, 1e-12);
  FixedEstimator fixed(paper_J_init());
  std::mt19937 rng(3);
  double worst[4] = {0, 0, 0, 0};
  const int n = 3000;  // 30 s
  for (int k = 1; k <= n; ++k) {
    const double t = 0.01 * k;
    const Vector3d dW = random_step(rng);
    const Vector3d dT = truth(t) * dW;
    JacobianEstimator* all[4] = {&broyden, &rls, &kalman, &fixed};
    for (int i = 0; i < 4; ++i) {
      all[i]->update(dW, dT);
      if (k > 500) worst[i] = std::max(worst[i], (all[i]->J() - truth(t)).norm());
    }
  }
  EXPECT_LT(worst[0], 0.01);  // Broyden
  EXPECT_LT(worst[1], 0.01);  // RLS
  EXPECT_LT(worst[2], 0.01);  // Kalman
  EXPECT_GT(worst[3], 0.2);   // the fixed one does not follow (the test can fail)
}

TEST(Convergence, KalmanCovarianceShrinksOnlyWhereExcited) {
  KalmanEstimator kalman(paper_J_init(), 0.0, 1e-10, 0.1);
  std::mt19937 rng(5);
  std::normal_distribution<double> normal;
  for (int k = 0; k < 200; ++k) {
    const Vector3d dW(2e-3 * normal(rng), 0, 0);
    kalman.update(dW, paper_J_init() * dW);
  }
  const Matrix3d s = kalman.J_std();
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(s(i, 0), 1e-3);                   // column x of J: excited
    EXPECT_NEAR(s(i, 1), std::sqrt(0.1), 1e-9);  // y, z: untouched prior
    EXPECT_NEAR(s(i, 2), std::sqrt(0.1), 1e-9);
  }
}

TEST(LeakyBroyden, RelaxesToThePriorWhenTheRobotStops) {
  const Matrix3d prior = Vector3d(-0.25, 1.0, -0.25).asDiagonal();
  LeakyBroydenEstimator leaky(paper_J_init(), prior, 0.5, 1e-2);
  BroydenEstimator plain(paper_J_init());
  // Learn coupled_J, then stand still for 5 s.
  std::mt19937 rng(11);
  for (int k = 0; k < 500; ++k) {
    const Vector3d dW = random_step(rng);
    leaky.update(dW, coupled_J() * dW);
    plain.update(dW, coupled_J() * dW);
  }
  EXPECT_LT((leaky.J() - coupled_J()).norm(), 0.05);  // biased toward the prior, but on the data
  const Matrix3d learnt = plain.J();
  for (int k = 0; k < 500; ++k) {
    EXPECT_EQ(leaky.update(Vector3d::Zero(), Vector3d::Zero()), EstimatorStatus::kSkipped);
    EXPECT_EQ(plain.update(Vector3d::Zero(), Vector3d::Zero()), EstimatorStatus::kSkipped);
  }
  EXPECT_EQ(plain.J(), learnt);                          // Broyden freezes (Eq. 13)
  EXPECT_LT((leaky.J() - prior).norm(), 0.01 * (coupled_J() - prior).norm());  // (0.99)^500 < 0.7 %
}

// ------------------------------------------------------------------ bad input

TEST(BadInput, EveryEstimatorKeepsAFiniteJAndSaysWhatHappened) {
  for (const auto& [name, make] : all_estimators()) {
    auto estimator = make(paper_J_init());
    const Vector3d good_dW(1e-3, 5e-4, -8e-4);
    estimator->update(good_dW, coupled_J() * good_dW);  // one good step first (fulcrum: primes from nominal)
    Matrix3d before = estimator->J();
    const bool leaks = name == "leaky-broyden";  // its leak toward the prior runs on every call
    const auto expect = [&](const Vector3d& dW, const Vector3d& dT, EstimatorStatus status, const char* what) {
      EXPECT_EQ(estimator->update(dW, dT), status) << name << ": " << what;
      EXPECT_TRUE(estimator->J().allFinite()) << name << ": " << what;
      if (leaks) before += 1e-3 * (paper_J_init() - before);
      EXPECT_LT((estimator->J() - before).norm(), leaks ? 1e-15 : std::numeric_limits<double>::min()) << name << ": " << what;
      before = estimator->J();
    };
    const EstimatorHealth h0 = estimator->health();
    expect(Vector3d::Zero(), Vector3d::Zero(), EstimatorStatus::kSkipped, "dW = 0");
    expect(Vector3d(5e-5, 0, 0), Vector3d(-1e-5, 0, 0), EstimatorStatus::kSkipped, "below r_eps");
    expect(Vector3d(kNaN, 0, 1e-3), Vector3d(0, 0, 1e-3), EstimatorStatus::kRejected, "NaN dW");
    expect(Vector3d(1e-3, 0, 0), Vector3d(kNaN, 0, 0), EstimatorStatus::kRejected, "NaN dT");
    expect(Vector3d(kInf, 0, 0), Vector3d(1e-3, 0, 0), EstimatorStatus::kRejected, "Inf dW");
    expect(Vector3d(1e-3, 0, 0), Vector3d(0, -kInf, 0), EstimatorStatus::kRejected, "-Inf dT");
    expect(Vector3d(1e300, 0, 0), Vector3d(1e-3, 0, 0), EstimatorStatus::kRejected, "1e300 dW");
    expect(Vector3d(1e-3, 0, 0), Vector3d(0, 0, 1e300), EstimatorStatus::kRejected, "1e300 dT");
    expect(Vector3d(0.5, 0, 0), Vector3d(0.5, 0, 0), EstimatorStatus::kRejected, "0.5 m in 10 ms");
    const EstimatorHealth h = estimator->health();
    EXPECT_EQ(h.skipped - h0.skipped, 2u) << name;
    EXPECT_EQ(h.rejected - h0.rejected, 7u) << name;
    EXPECT_EQ(h.last_status, EstimatorStatus::kRejected) << name;
    // Non-finite absolute samples are rejected as well, and good ones still work after all that.
    EXPECT_EQ(estimator->update_absolute(Vector3d(kNaN, 0, 0), Vector3d(0, 0.25, 0)), EstimatorStatus::kRejected);
    estimator->begin_sequence();
    EXPECT_EQ(estimator->update_absolute(Vector3d(0, 0, 0), Vector3d(0, 0.25, 0)), EstimatorStatus::kPrimed) << name;
    const EstimatorStatus after = estimator->update_absolute(Vector3d(1e-3, 0, 0), Vector3d(-2e-4, 0.25, 0));
    EXPECT_TRUE(after == EstimatorStatus::kUpdated || after == EstimatorStatus::kSkipped) << name;
    EXPECT_TRUE(estimator->J().allFinite()) << name;
  }
}

TEST(BadInput, IllConditionedUpdateIsRevertedToTheLastGoodJ) {
  BroydenEstimator broyden(paper_J_init(), 1.0, 1e-4);
  const Vector3d dW(1e-3, 0, 0);
  // dT = 0 with alpha = 1 would zero the first column: J singular.
  EXPECT_EQ(broyden.update(dW, Vector3d(0, 0, 0)), EstimatorStatus::kReverted);
  EXPECT_EQ(broyden.J(), paper_J_init());
  EXPECT_EQ(broyden.health().reverted, 1u);
  // Just inside the bound is accepted: J_xx = 1e-3 * ... pick kappa_F < 1e3.
  EXPECT_EQ(broyden.update(dW, Vector3d(-1e-5, 0, 0)), EstimatorStatus::kUpdated);  // J_xx = -0.01
  EXPECT_NEAR(broyden.J()(0, 0), -0.01, 1e-15);
  EXPECT_LE(frobenius_condition_number(broyden.J()), 1e3);
  // An exactly singular candidate (det = 0) as well.
  BroydenEstimator singular(Matrix3d::Identity(), 1.0, 1e-4);
  EXPECT_EQ(singular.update(Vector3d(0, 1e-3, 0), Vector3d::Zero()), EstimatorStatus::kReverted);
  // Run-away norm: refused by max_norm (max_condition relaxed to isolate it).
  EstimatorLimits loose;
  loose.max_condition = 1e6;
  BroydenEstimator big(paper_J_init(), 1.0, 1e-4, loose);
  EXPECT_EQ(big.update(Vector3d(1e-4, 0, 0), Vector3d(0.09, 0, 0)), EstimatorStatus::kUpdated);  // J_xx = 900
  EXPECT_EQ(big.update(Vector3d(0, 0, 1e-4), Vector3d(0, 0, 0.09)), EstimatorStatus::kReverted);  // ||J||_F > 1e3
}

TEST(BadInput, FrobeniusConditionBracketsTheTwoNormOne) {
  std::mt19937 rng(1);
  std::normal_distribution<double> normal;
  for (int k = 0; k < 200; ++k) {
    Matrix3d J;
    for (int i = 0; i < 9; ++i) J(i) = normal(rng);
    const double kf = frobenius_condition_number(J);
    Eigen::JacobiSVD<Matrix3d> svd(J);
    const double k2 = svd.singularValues()(0) / svd.singularValues()(2);
    EXPECT_GE(kf, k2 * (1 - 1e-12));
    EXPECT_LE(kf, 3 * k2 * (1 + 1e-12));
  }
  EXPECT_EQ(frobenius_condition_number(Matrix3d::Zero()), kInf);
  EXPECT_EQ(frobenius_condition_number(Matrix3d::Constant(kNaN)), kInf);
}

// ------------------------------------------------------------------ configuration errors

TEST(Configuration, BadJ0IsAClearErrorAtConstruction) {
  Matrix3d singular = paper_J_init();
  singular(0, 0) = 0.0;
  Matrix3d nan_J = paper_J_init();
  nan_J(1, 2) = kNaN;
  Matrix3d ill = paper_J_init();
  ill(2, 2) = -1e-5;
  for (const auto& [name, make] : all_estimators()) {
    for (const Matrix3d& bad : {singular, nan_J, ill, Matrix3d(Matrix3d::Zero())})
      expect_config_error([&, m = make] { m(bad); }, ".J0");
    auto good = make(paper_J_init());
    expect_config_error([&] { good->reset(singular); }, ".J0");
    EXPECT_EQ(good->J(), paper_J_init()) << name;  // a refused reset leaves the estimator alone
  }
  // ALAM's structure.
  expect_config_error([] { AdaptiveLeverArmEstimator alam(coupled_J()); }, "AdaptiveLeverArmEstimator.J0");
  Matrix3d yy = paper_J_init();
  yy(1, 1) = 0.9;
  expect_config_error([&] { AdaptiveLeverArmEstimator a(yy); }, "AdaptiveLeverArmEstimator.J0");
}

TEST(Configuration, OutOfRangeParametersNameTheParameter) {
  const Matrix3d J0 = paper_J_init();
  expect_config_error([&] { BroydenEstimator(J0, 0.0); }, "BroydenEstimator.alpha");
  expect_config_error([&] { BroydenEstimator(J0, 1.5); }, "BroydenEstimator.alpha");
  expect_config_error([&] { BroydenEstimator(J0, kNaN); }, "BroydenEstimator.alpha");
  expect_config_error([&] { BroydenEstimator(J0, 0.5, 0.0); }, "BroydenEstimator.r_eps");
  expect_config_error([&] { BroydenEstimator(J0, 0.5, -1e-4); }, "BroydenEstimator.r_eps");
  expect_config_error([&] { AdaptiveLeverArmEstimator(J0, 0.0); }, "AdaptiveLeverArmEstimator.lam");
  expect_config_error([&] { AdaptiveLeverArmEstimator(J0, 1.01); }, "AdaptiveLeverArmEstimator.lam");
  expect_config_error([&] { AdaptiveLeverArmEstimator(J0, 0.6, 1e-4, 0); }, "AdaptiveLeverArmEstimator.window");
  expect_config_error([&] { AdaptiveLeverArmEstimator(J0, 0.6, 1e-4, 1, -1.0); }, "AdaptiveLeverArmEstimator.axis_eps");
  expect_config_error([&] { RlsEstimator(J0, 0.0); }, "RlsEstimator.forgetting");
  expect_config_error([&] { RlsEstimator(J0, 1.1); }, "RlsEstimator.forgetting");
  expect_config_error([&] { RlsEstimator(J0, 0.99, -1.0); }, "RlsEstimator.p0");
  expect_config_error([&] { RlsEstimator(J0, 0.99, 1e6, 1e-4, 1.0); }, "RlsEstimator.max_trace");
  expect_config_error([&] { KalmanEstimator(J0, -1e-6); }, "KalmanEstimator.process_noise");
  expect_config_error([&] { KalmanEstimator(J0, 1e-6, 0.0); }, "KalmanEstimator.measurement_noise");
  expect_config_error([&] { KalmanEstimator(J0, 1e-6, 1e-10, -0.1); }, "KalmanEstimator.p0");
  expect_config_error([&] { LeakyBroydenEstimator(J0, 0.5, 1.0); }, "LeakyBroydenEstimator.leak");
  expect_config_error([&] { LeakyBroydenEstimator(J0, 0.5, -0.1); }, "LeakyBroydenEstimator.leak");
  expect_config_error([&] { LeakyBroydenEstimator(J0, Matrix3d::Zero()); }, "LeakyBroydenEstimator.J_prior");
  // Rank one: every cofactor is 0, so the guard must not read 0 <= 0 as "well conditioned".
  expect_config_error([&] { LeakyBroydenEstimator(J0, Matrix3d::Ones()); }, "LeakyBroydenEstimator.J_prior");
  expect_config_error([&] { FulcrumEstimator(J0, 1); }, "FulcrumEstimator.window");
  expect_config_error([&] { FulcrumEstimator(J0, 50, 1e-4, 0.0); }, "FulcrumEstimator.min_spread_rad");
  expect_config_error([&] { FulcrumEstimator(J0, 50, 1e-4, 0.01, 0.0); }, "FulcrumEstimator.probe_length_m");
  EstimatorLimits limits;
  limits.max_condition = 0.5;
  expect_config_error([&] { BroydenEstimator(J0, 0.5, 1e-4, limits); }, "BroydenEstimator.limits.max_condition");
  limits = EstimatorLimits{};
  limits.max_step_m = -1.0;
  expect_config_error([&] { FixedEstimator(J0, 1e-4, limits); }, "FixedEstimator.limits.max_step_m");
}

// ------------------------------------------------------------------ safe inverse

TEST(SafeInverse, ExactWhenWellConditionedBoundedOtherwise) {
  BroydenEstimator broyden(coupled_J());
  EXPECT_LT((broyden.safe_inverse() * coupled_J() - Matrix3d::Identity()).norm(), 1e-14);
  const Matrix3d nearly_singular = Vector3d(-0.01, 1.0, -0.3).asDiagonal();
  const Matrix3d inverse = clamped_inverse(nearly_singular);
  Eigen::JacobiSVD<Matrix3d> svd(inverse);
  EXPECT_NEAR(svd.singularValues()(0), 1.0 / kSafeInverseMinSingularValue, 1e-12);  // gain capped at 20
  EXPECT_NEAR(inverse(0, 0), -20.0, 1e-12);                                         // sign kept
  EXPECT_NEAR(inverse(2, 2), 1.0 / -0.3, 1e-12);                                   // untouched elsewhere
  EXPECT_EQ(clamped_inverse(Matrix3d::Constant(kNaN)), Matrix3d::Zero());
  EXPECT_EQ(clamped_inverse(coupled_J(), 0.0), Matrix3d::Zero());
  // The singular values it reports are J's (from the same decomposition).
  Vector3d singular;
  clamped_inverse(nearly_singular, kSafeInverseMinSingularValue, &singular);
  EXPECT_LT((singular - Vector3d(1.0, 0.3, 0.01)).cwiseAbs().maxCoeff(), 1e-15);
  clamped_inverse(coupled_J(), kSafeInverseMinSingularValue, &singular);
  EXPECT_LT((singular - linalg::singular_values(coupled_J())).cwiseAbs().maxCoeff(), 1e-14);
  clamped_inverse(Matrix3d::Constant(kNaN), kSafeInverseMinSingularValue, &singular);
  EXPECT_TRUE(singular.array().isNaN().all());
}

// ------------------------------------------------------------------ run-time swap

/// What a controller does: hold the interface, never the concrete type.
struct TargetingUser {
  JacobianEstimator* estimator = nullptr;
  Vector3d wrist_step_for(const Vector3d& I_tip_step) const { return estimator->safe_inverse() * I_tip_step; }
};

TEST(Interface, EstimatorsAreSwappableAtRunTime) {
  BroydenEstimator broyden(paper_J_init());
  FixedEstimator fixed(coupled_J());
  TargetingUser user{&broyden};
  const Vector3d target(1e-3, 0, 0);
  EXPECT_NEAR(user.wrist_step_for(target).x(), 1e-3 / -0.15, 1e-15);
  user.estimator = &fixed;
  EXPECT_LT((coupled_J() * user.wrist_step_for(target) - target).norm(), 1e-15);
  std::unique_ptr<JacobianEstimator> copy = broyden.clone();
  broyden.update(Vector3d(1e-3, 0, 0), Vector3d(-2e-4, 0, 0));
  EXPECT_EQ(copy->J(), paper_J_init());  // the clone is independent
  EXPECT_STREQ(copy->name(), "broyden");
}

// ------------------------------------------------------------------ insertion frame

TEST(InsertionFrame, NominalPoseAndRightHandedness) {
  const InsertionFrame frame = InsertionFrame::from_probe_axis(Vector3d(1, 0, 0));
  Matrix3d expected;
  expected << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // x_I = -y_O, y_I = x_O, z_I = z_O
  EXPECT_LT((frame.R_IO() - expected).norm(), 1e-15);
  EXPECT_FALSE(frame.used_fallback());
  std::mt19937 rng(2);
  for (int k = 0; k < 100; ++k) {
    const Vector3d axis = random_step(rng);
    const InsertionFrame f = InsertionFrame::from_probe_axis(axis);
    EXPECT_LT((f.R_IO() * f.R_IO().transpose() - Matrix3d::Identity()).norm(), 1e-14);
    EXPECT_NEAR(f.R_IO().determinant(), 1.0, 1e-14);
    EXPECT_LT((f.vector_to_insertion(axis.normalized()) - Vector3d::UnitY()).norm(), 1e-14);
    if (!f.used_fallback()) {
      EXPECT_GE(f.R_IO().row(2).z(), 0.0);  // z_I as up as possible
    }
  }
}

TEST(InsertionFrame, FallbackWhenTheAxisIsVertical) {
  const InsertionFrame f = InsertionFrame::from_probe_axis(Vector3d(0.01, 0, -1));
  EXPECT_TRUE(f.used_fallback());
  EXPECT_LT((f.R_IO() * f.R_IO().transpose() - Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_LT((f.axis() - Vector3d(0.01, 0, -1).normalized()).norm(), 1e-15);
  EXPECT_THROW(InsertionFrame::from_probe_axis(Vector3d::Zero()), ConfigError);
  EXPECT_THROW(InsertionFrame::from_probe_axis(Vector3d(kNaN, 0, 1)), ConfigError);
}

TEST(InsertionFrame, TransformsPointsVectorsAndJ) {
  const Vector3d W(0.3, 0.1, -0.2), T = W + 0.25 * Vector3d(1, 0.3, -0.2).normalized();
  const InsertionFrame f = InsertionFrame::from_points(W, T);
  EXPECT_LT(f.point_to_insertion(W).norm(), 1e-15);
  EXPECT_LT((f.point_to_insertion(T) - Vector3d(0, 0.25, 0)).norm(), 1e-15);
  EXPECT_LT((f.point_to_base(f.point_to_insertion(T)) - T).norm(), 1e-15);
  // A J in the base frame maps base vectors; in I it must map I vectors the same way.
  const Matrix3d O_J = f.J_to_base(coupled_J());
  const Vector3d O_dW(1e-3, -2e-3, 3e-4);
  EXPECT_LT((f.vector_to_insertion(O_J * O_dW) - coupled_J() * f.vector_to_insertion(O_dW)).norm(), 1e-17);
  EXPECT_LT((f.J_to_insertion(O_J) - coupled_J()).norm(), 1e-15);
}

// ------------------------------------------------------------------ fulcrum

TEST(Fulcrum, FindsTheTrocarAndItsLeverArm) {
  const double L = 0.25, d = 0.2;
  const Vector3d pivot(0, d, 0);
  FulcrumEstimator fulcrum(paper_J_init(), 50);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-0.02, 0.02);
  Vector3d W = Vector3d::Zero();
  for (int k = 0; k < 200; ++k) {
    const Vector3d T = W + L * (pivot - W).normalized();
    fulcrum.update_absolute(W, T);
    W = Vector3d(u(rng), 0.3 * u(rng), u(rng));
  }
  ASSERT_TRUE(fulcrum.has_pivot());
  EXPECT_LT((fulcrum.pivot() - pivot).norm(), 1e-12);
  // Back at the nominal pose: J = diag(-(L - d) / d, 1, -(L - d) / d) = diag(-0.25, 1, -0.25).
  fulcrum.update_absolute(Vector3d(0, 0, 0.005), Vector3d(0, 0, 0.005) + L * (pivot - Vector3d(0, 0, 0.005)).normalized());
  fulcrum.update_absolute(Vector3d::Zero(), Vector3d(0, L, 0));
  const Matrix3d expected = Vector3d(-(L - d) / d, 1.0, -(L - d) / d).asDiagonal();
  EXPECT_LT((fulcrum.J() - expected).norm(), 1e-10);
  // The lever arm is the true local J: compare with finite differences of the rigid-probe geometry.
  const Vector3d W0(0.01, -0.005, 0.004);
  auto tip = [&](const Vector3d& w) { return Vector3d(w + L * (pivot - w).normalized()); };
  Matrix3d numeric;
  for (int j = 0; j < 3; ++j) {
    const Vector3d h = 1e-7 * Vector3d::Unit(j);
    numeric.col(j) = (tip(W0 + h) - tip(W0 - h)) / 2e-7;
  }
  EXPECT_LT((FulcrumEstimator::lever_arm_jacobian(W0, tip(W0), pivot) - numeric).norm(), 1e-7);
}

TEST(Fulcrum, ParallelAxesAreNotEnoughToLocateAPoint) {
  FulcrumEstimator fulcrum(paper_J_init(), 20);
  for (int k = 0; k < 50; ++k) {  // pure translation: all axes parallel (free space)
    const Vector3d W(1e-3 * k, 0, 0);
    const EstimatorStatus s = fulcrum.update_absolute(W, W + Vector3d(0, 0.25, 0));
    if (k > 0) {
      EXPECT_EQ(s, EstimatorStatus::kSkipped);
    }
  }
  EXPECT_FALSE(fulcrum.has_pivot());
  EXPECT_EQ(fulcrum.J(), paper_J_init());
}

// ------------------------------------------------------------------ reconstruction

TEST(Reconstruction, APosterioriAndAPrioriAsDefined) {
  const int n = 400;
  MatrixX3dRowMajor W(n, 3), T(n, 3);
  std::mt19937 rng(4);
  Vector3d w = Vector3d::Zero();
  for (int k = 0; k < n; ++k) {
    if (k % 50 != 10) w += random_step(rng);  // one stationary step every 50
    W.row(k) = w.transpose();
    T.row(k) = (coupled_J() * w + Vector3d(0, 0.25, 0)).transpose();
  }
  BroydenEstimator estimator(paper_J_init());
  const Reconstruction r = reconstruct(estimator, W, T);
  ASSERT_EQ(r.size(), n);
  EXPECT_EQ(r.status[0], EstimatorStatus::kPrimed);
  EXPECT_EQ(r.T_rec.row(0), T.row(0));
  EXPECT_EQ(r.T_rec_apriori.row(0), T.row(0));
  // Replay by hand with a second estimator.
  BroydenEstimator manual(paper_J_init());
  Vector3d post = T.row(0).transpose(), prior = post;
  int skipped = 0;
  for (int k = 1; k < n; ++k) {
    const Vector3d dW = (W.row(k) - W.row(k - 1)).transpose();
    const Matrix3d J_prev = manual.J();
    const EstimatorStatus s = manual.update(dW, (T.row(k) - T.row(k - 1)).transpose());
    EXPECT_EQ(s, r.status[k]);
    skipped += s == EstimatorStatus::kSkipped;
    post += manual.J() * dW;
    prior += J_prev * dW;
    ASSERT_LT((r.T_rec.row(k).transpose() - post).norm(), 1e-15);
    ASSERT_LT((r.T_rec_apriori.row(k).transpose() - prior).norm(), 1e-15);
    ASSERT_LT((r.error.row(k) - (T.row(k) - r.T_rec.row(k))).norm(), 1e-18);
    ASSERT_EQ(r.J(k), manual.J());
  }
  EXPECT_EQ(skipped, n / 50);
  EXPECT_EQ(estimator.J(), r.J(n - 1));  // runs on the estimator given
  // The a-posteriori error is smaller than the a-priori one (it has seen dT_k).
  EXPECT_LT(r.statistics.mean_m, r.statistics_apriori.mean_m);
  // reset = true: a second run gives the same; reset = false warm-starts (smaller error).
  const Reconstruction again = reconstruct(estimator, W, T);
  EXPECT_EQ(again.T_rec, r.T_rec);
  const Reconstruction warm = reconstruct(estimator, W, T, false);
  EXPECT_LT(warm.statistics_apriori.mean_m, r.statistics_apriori.mean_m);
}

TEST(Reconstruction, Statistics) {
  MatrixX3dRowMajor e(4, 3);
  e << 0, 0, 0, 3, 4, 0, 0, 0, 1, 0, 0, -2;  // norms 0, 5, 1, 2
  const ReconstructionStatistics s = reconstruction_statistics(e);
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.mean_m, 2.0);
  EXPECT_DOUBLE_EQ(s.std_m, std::sqrt((4.0 + 9.0 + 1.0 + 0.0) / 4.0));
  EXPECT_DOUBLE_EQ(s.rms_m, std::sqrt(30.0 / 4.0));
  EXPECT_DOUBLE_EQ(s.max_m, 5.0);
}

TEST(Reconstruction, RejectsInconsistentOrNonFiniteArrays) {
  BroydenEstimator estimator(paper_J_init());
  MatrixX3dRowMajor W = MatrixX3dRowMajor::Zero(5, 3), T = MatrixX3dRowMajor::Zero(4, 3);
  EXPECT_THROW(reconstruct(estimator, W, T), ConfigError);
  T = MatrixX3dRowMajor::Zero(5, 3);
  T(3, 1) = kNaN;
  expect_config_error([&] { reconstruct(estimator, W, T); }, "T: row 3");
  EXPECT_THROW(reconstruct(estimator, MatrixX3dRowMajor(0, 3), MatrixX3dRowMajor(0, 3)), ConfigError);
}

// ---------------------------------------------------------------- the registry

TEST(EstimatorRegistry, EveryNameBuildsItsEstimatorWithItsDefaultsOrTheGivenParameters) {
  const Eigen::Matrix3d J0 = Eigen::Vector3d(-0.2, 1.0, -0.2).asDiagonal();
  ASSERT_EQ(estimator_names().size(), 8u);
  for (const std::string& name : estimator_names()) {
    std::unique_ptr<JacobianEstimator> e = make_estimator(name, J0);
    ASSERT_NE(e, nullptr) << name;
    EXPECT_EQ(std::string(e->name()), name);  // one name: the registry's is the estimator's own
    EXPECT_TRUE(e->J().isApprox(J0)) << name;
  }
  // Defaults from the constructors; parameters override them; others are ignored.
  EstimatorParameters p;
  p.alpha = 0.25;
  p.process_noise = 1e-5;
  auto broyden = make_estimator("broyden", J0, p);
  EXPECT_DOUBLE_EQ(dynamic_cast<BroydenEstimator&>(*broyden).alpha(), 0.25);
  EXPECT_DOUBLE_EQ(dynamic_cast<BroydenEstimator&>(*make_estimator("broyden", J0)).alpha(),
                   BroydenEstimator::kDefaultAlpha);
  EXPECT_NE(make_estimator("kalman", J0, p), nullptr);
  p.alpha = 7.0;  // out of range: the constructor names it
  expect_config_error([&] { make_estimator("broyden", J0, p); }, "alpha");
  expect_config_error([&] { make_estimator("oracle", J0); }, "estimator", "expected one of fixed, alam, broyden");
}

}  // namespace
}  // namespace freewrist
