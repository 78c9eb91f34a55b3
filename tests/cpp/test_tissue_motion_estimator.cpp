// TissueMotionEstimator: configuration errors, the statuses and what each
// leaves of the state, J on noise-free data with a known sinusoid, the
// breathing frequency found from far starts, excitation awareness.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "expect_config_error.hpp"
#include "freewrist/config_error.hpp"
#include "freewrist/estimation/estimation.hpp"

namespace freewrist {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDt = 0.01;

Matrix3d coupled_J() {
  Matrix3d J;
  J << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
  return J;
}

/// The tissue's own motion: a sinusoid per axis (same phase) plus a constant drift velocity.
struct Breathing {
  Vector3d amplitude_m = Vector3d(0.4e-3, 0.1e-3, 0.8e-3);
  double frequency_hz = 0.3;
  double phase_rad = 0.7;
  Vector3d drift_m_s = Vector3d::Zero();
  Vector3d at(double t) const { return amplitude_m * std::sin(2 * EIGEN_PI * frequency_hz * t + phase_rad) + drift_m_s * t; }
};

/// Random 0.2-3 mm steps in random directions.
Vector3d random_step(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> length(2e-4, 3e-3);
  Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized() * length(rng);
}

/// Everything update() may change, to compare bit for bit.
struct Snapshot {
  TissueMotionEstimator::StateMatrix X;
  TissueMotionEstimator::Matrix6d P;
  Matrix3d J;
  double frequency_hz;
  std::vector<double> powers;
  TissueMotionEstimate motion;
  explicit Snapshot(const TissueMotionEstimator& e)
      : X(e.state()), P(e.covariance()), J(e.J()), frequency_hz(e.breathing_frequency_hz()), motion(e.tissue_motion()) {
    for (int j = 0; j < e.frequency_bins(); ++j) powers.push_back(e.bin_power(j));
  }
  bool operator==(const Snapshot& o) const {
    return X == o.X && P == o.P && J == o.J && frequency_hz == o.frequency_hz && powers == o.powers &&
           motion.I_displacement_m == o.motion.I_displacement_m && motion.I_velocity_m_s == o.motion.I_velocity_m_s;
  }
};

// ------------------------------------------------------------------ configuration

TEST(TissueMotion, EveryBadFieldIsNamed) {
  const Matrix3d J0 = paper_initial_J();
  const auto bad = [&](const char* field, const std::function<void(TissueMotionConfig&)>& spoil) {
    TissueMotionConfig c;
    spoil(c);
    expect_config_error([&] { TissueMotionEstimator e(J0, c); },
                        std::string("TissueMotionEstimator.config.") + field);
  };
  bad("sample_period_s", [](auto& c) { c.sample_period_s = 0.0; });
  bad("sample_period_s", [](auto& c) { c.sample_period_s = kNaN; });
  bad("measurement_noise_m", [](auto& c) { c.measurement_noise_m = -1e-6; });
  bad("J_prior_std_lateral", [](auto& c) { c.J_prior_std_lateral = 0.0; });
  bad("J_prior_std_axial", [](auto& c) { c.J_prior_std_axial = kInf; });
  bad("J_change_per_m", [](auto& c) { c.J_change_per_m = -1.0; });
  bad("J_memory_s", [](auto& c) { c.J_memory_s = 0.0; });
  bad("J_memory_s", [](auto& c) { c.J_memory_s = kNaN; });
  bad("breathing_amplitude_prior_m", [](auto& c) { c.breathing_amplitude_prior_m = 0.0; });
  bad("breathing_drift_m_per_sqrt_s", [](auto& c) { c.breathing_drift_m_per_sqrt_s = -1e-4; });
  bad("drift_velocity_prior_m_s", [](auto& c) { c.drift_velocity_prior_m_s = kNaN; });
  bad("drift_velocity_walk_m_s_per_sqrt_s", [](auto& c) { c.drift_velocity_walk_m_s_per_sqrt_s = kInf; });
  bad("initial_frequency_hz", [](auto& c) { c.initial_frequency_hz = 0.7; });
  bad("min_frequency_hz", [](auto& c) { c.min_frequency_hz = 0.0; });
  bad("max_frequency_hz", [](auto& c) { c.max_frequency_hz = 0.05; });
  bad("max_frequency_hz", [](auto& c) { c.max_frequency_hz = 30.0; });  // above a quarter of 100 Hz
  bad("frequency_step_hz", [](auto& c) { c.frequency_step_hz = 0.001; });  // 501 bins
  bad("frequency_step_hz", [](auto& c) { c.frequency_step_hz = 0.4; });    // 2 bins
  bad("frequency_memory_s", [](auto& c) { c.frequency_memory_s = 0.05; });
  expect_config_error([&] { TissueMotionEstimator e(J0, {}, 0.0); }, "TissueMotionEstimator.r_eps");
  expect_config_error([&] { TissueMotionEstimator e(Matrix3d::Zero()); }, "TissueMotionEstimator.J0");
  TissueMotionConfig never;
  never.J_memory_s = kInf;  // allowed: J's certainty never decays
  EXPECT_NO_THROW(TissueMotionEstimator(J0, never));
}

// ------------------------------------------------------------------ statuses

TEST(TissueMotion, StatusesAndWhatEachLeaves) {
  EstimatorLimits limits;
  limits.max_condition = 50.0;  // coupled_J's kappa_F is 6, the paper's J_init's 9.6: room to learn
  TissueMotionEstimator e(paper_initial_J(), {}, 1e-4, limits);
  EXPECT_STREQ(e.name(), "tissue-motion");
  EXPECT_TRUE(e.tissue_motion().modelled);
  std::mt19937 rng(5);
  const Breathing b;
  for (int k = 1; k <= 300; ++k) {
    const Vector3d dW = random_step(rng);
    e.update(dW, coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt));
  }

  // |dW| < r_eps: SKIPPED, J bit for bit unchanged, the tissue states learn.
  Snapshot before(e);
  EXPECT_EQ(e.update(Vector3d(5e-5, 0, 2e-5), Vector3d(2e-5, 0, -3e-5)), EstimatorStatus::kSkipped);
  EXPECT_EQ(e.J(), before.J);
  EXPECT_EQ(e.state().topRows<3>(), before.X.topRows<3>());
  EXPECT_NE(e.state().bottomRows<3>(), before.X.bottomRows<3>());
  const double forget = kDt / 300.0;
  const Matrix3d bound = Vector3d(0.3 * 0.3, 0.05 * 0.05, 0.3 * 0.3).asDiagonal();
  EXPECT_LT((e.covariance().topLeftCorner<3, 3>() - ((1.0 - forget) * before.P.topLeftCorner<3, 3>() + forget * bound))
                .norm(),
            1e-18)
      << "a still sample only relaxes J's covariance toward its bound";

  // Non-finite or a glitch: REJECTED, J unchanged, but the breathing goes on (the phasors rotate).
  before = Snapshot(e);
  for (const auto& [dW, dT] : {std::pair<Vector3d, Vector3d>{Vector3d(kNaN, 0, 0), Vector3d::Zero()},
                               {Vector3d(1e-3, 0, 0), Vector3d(0, kInf, 0)},
                               {Vector3d(1e300, 0, 0), Vector3d(1e-3, 0, 0)},
                               {Vector3d(0.2, 0, 0), Vector3d(0.2, 0, 0)}}) {
    const Snapshot s(e);
    EXPECT_EQ(e.update(dW, dT), EstimatorStatus::kRejected);
    EXPECT_EQ(e.J(), s.J);
    const double theta = 2 * EIGEN_PI * s.frequency_hz * kDt;
    const Vector3d c_expected = std::cos(theta) * s.X.row(3).transpose() - std::sin(theta) * s.X.row(4).transpose();
    EXPECT_LT((e.state().row(3).transpose() - c_expected).norm(), 1e-18);
    EXPECT_EQ(e.breathing_frequency_hz(), s.frequency_hz);
  }
  EXPECT_EQ(e.health().rejected, 4u);

  // REVERTED: the sample takes no part (the same state as a REJECTED call
  // gives: the time update alone), J as before.
  before = Snapshot(e);
  auto twin = e.clone();
  EXPECT_EQ(twin->update(Vector3d(kNaN, 0, 0), Vector3d::Zero()), EstimatorStatus::kRejected);
  const EstimatorHealth h0 = e.health();
  // A 3 mm step along x whose dT takes J_xx to about zero: kappa_F beyond 50.
  const Vector3d dW_revert(3e-3, 0.0, 0.0);
  EXPECT_EQ(e.update(dW_revert, e.J() * dW_revert - Vector3d(e.J()(0, 0) * 3e-3, 0.0, 0.0)),
            EstimatorStatus::kReverted);
  EXPECT_TRUE(Snapshot(e) == Snapshot(static_cast<const TissueMotionEstimator&>(*twin)));
  EXPECT_EQ(e.J(), before.J);
  EXPECT_FALSE(Snapshot(e) == before) << "the phasors rotated";
  EXPECT_EQ(e.health().reverted, h0.reverted + 1);
  EXPECT_EQ(e.health().updates_applied, h0.updates_applied);
  // ... and a good sample after it is used normally.
  EXPECT_EQ(e.update(Vector3d(1e-3, 0, 0), coupled_J() * Vector3d(1e-3, 0, 0)), EstimatorStatus::kUpdated);

  // A tip jump no tissue makes (1 mm in 10 ms, robot still; 5 mm with a 1 mm
  // step): REJECTED by the plausibility gate, as a NaN would be.
  for (const auto& [dW, dT] : {std::pair<Vector3d, Vector3d>{Vector3d::Zero(), Vector3d(0, 1e-3, 0)},
                               {Vector3d(1e-3, 0, 0), Vector3d(0, 5e-3, 0)}}) {
    const Snapshot s(e);
    auto nan_twin = e.clone();
    nan_twin->update(Vector3d(kNaN, 0, 0), Vector3d::Zero());
    const EstimatorHealth h = e.health();
    EXPECT_EQ(e.update(dW, dT), EstimatorStatus::kRejected);
    EXPECT_EQ(e.J(), s.J);
    EXPECT_TRUE(Snapshot(e) == Snapshot(static_cast<const TissueMotionEstimator&>(*nan_twin)));
    EXPECT_EQ(e.health().rejected, h.rejected + 1);
    EXPECT_EQ(e.health().skipped, h.skipped);
  }
  // Just inside the gate, still: a sample of the tissue (SKIPPED). 0.2 mm + 6 sigmas = 0.23 mm.
  EXPECT_EQ(e.update(Vector3d::Zero(), Vector3d(0, 0.15e-3, 0)), EstimatorStatus::kSkipped);

  // Absolute samples: the first of a sequence primes.
  e.begin_sequence();
  EXPECT_EQ(e.update_absolute(Vector3d::Zero(), Vector3d(0, 0.25, 0)), EstimatorStatus::kPrimed);
  EXPECT_EQ(e.update_absolute(Vector3d(1e-3, 0, 0), Vector3d(-2e-4, 0.25, 0)), EstimatorStatus::kUpdated);
}

TEST(TissueMotion, ResetCloneAndBeginSequence) {
  TissueMotionEstimator e(paper_initial_J());
  const Snapshot fresh(e);
  std::mt19937 rng(7);
  const Breathing b;
  for (int k = 1; k <= 500; ++k) {
    const Vector3d dW = random_step(rng);
    e.update(dW, coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt));
  }
  auto copy = e.clone();
  const Snapshot learned(e);
  EXPECT_FALSE(learned == fresh);
  // begin_sequence(): the displacement restarts at zero, everything learned is kept.
  e.begin_sequence();
  EXPECT_EQ(e.tissue_motion().I_displacement_m, Vector3d::Zero());
  EXPECT_EQ(e.state(), learned.X);
  EXPECT_EQ(e.breathing_frequency_hz(), learned.frequency_hz);
  // The clone is independent and equal.
  EXPECT_TRUE(Snapshot(static_cast<const TissueMotionEstimator&>(*copy)) == learned);
  e.reset();
  EXPECT_TRUE(Snapshot(e) == fresh);
  EXPECT_EQ(e.health().updates_applied, 0u);
  EXPECT_TRUE(Snapshot(static_cast<const TissueMotionEstimator&>(*copy)) == learned);
}

// ------------------------------------------------------------------ what it learns

TEST(TissueMotion, JExactOnNoiseFreeDataWithASinusoidFromFarStarts) {
  for (const double start_hz : {0.1, 0.6}) {
    TissueMotionConfig config;
    config.initial_frequency_hz = start_hz;
    TissueMotionEstimator e(paper_initial_J(), config);
    BroydenEstimator broyden(paper_initial_J());
    std::mt19937 rng(11);
    const Breathing b;
    const int n = 3000;
    for (int k = 1; k <= n; ++k) {
      const Vector3d dW = random_step(rng);
      const Vector3d dT = coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt);
      e.update(dW, dT);
      broyden.update(dW, dT);
    }
    EXPECT_LT((e.J() - coupled_J()).cwiseAbs().maxCoeff(), 1e-4) << start_hz;
    EXPECT_GT((broyden.J() - coupled_J()).cwiseAbs().maxCoeff(), 1e-3) << "Broyden reads the breathing as J";
    EXPECT_NEAR(e.breathing_frequency_hz(), b.frequency_hz, 2e-3) << start_hz;
    const TissueMotionEstimate t = e.tissue_motion();
    EXPECT_LT((t.I_breathing_amplitude_m - b.amplitude_m).norm(), 0.02 * b.amplitude_m.norm());
    // c is the breathing's value now: A sin(w t + phase).
    const Vector3d now = b.at(n * kDt);
    EXPECT_LT((t.I_breathing_m - now).norm(), 0.02 * b.amplitude_m.norm());
    const Vector3d velocity = b.amplitude_m * 2 * EIGEN_PI * b.frequency_hz *
                              std::cos(2 * EIGEN_PI * b.frequency_hz * n * kDt + b.phase_rad);
    EXPECT_LT((t.I_velocity_m_s - velocity).norm(), 0.03 * velocity.norm() + 1e-5);
    // d since the start of the sequence: its changes are the breathing's (the
    // reference itself is the breathing's mean: its phase was unknown at k = 0).
    const Vector3d d_end = t.I_displacement_m;
    for (int k = n + 1; k <= n + 150; ++k) {
      const Vector3d dW = random_step(rng);
      e.update(dW, coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt));
    }
    EXPECT_LT((e.tissue_motion().I_displacement_m - d_end - (b.at((n + 150) * kDt) - now)).norm(),
              0.03 * b.amplitude_m.norm());
  }
}

/// A hand moving W between random lateral waypoints (10-25 mm apart, 20-40
/// mm/s, minimum jerk) with pauses, and small moves in and out: dW per 10 ms.
std::vector<Vector3d> hand_sweep(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> lateral(-0.02, 0.02), axial(-0.004, 0.004), speed(0.02, 0.04),
      pause(0.0, 0.6);
  std::vector<Vector3d> steps;
  Vector3d at = Vector3d::Zero();
  while (static_cast<int>(steps.size()) < n) {
    const Vector3d to(lateral(rng), axial(rng), lateral(rng));
    const double duration = std::max(0.3, 1.875 * (to - at).norm() / speed(rng));
    const int m = static_cast<int>(duration / kDt);
    Vector3d previous = at;
    for (int i = 1; i <= m; ++i) {
      const double u = static_cast<double>(i) / m;
      const Vector3d p = at + (to - at) * (10 * u * u * u - 15 * u * u * u * u + 6 * u * u * u * u * u);
      steps.push_back(p - previous);
      previous = p;
    }
    for (int i = static_cast<int>(pause(rng) / kDt); i > 0; --i) steps.push_back(Vector3d::Zero());
    at = to;
  }
  steps.resize(static_cast<std::size_t>(n));
  return steps;
}

TEST(TissueMotion, FrequencyFoundFromFarStartsStillAndMoving) {
  std::mt19937 noise_rng(3);
  std::normal_distribution<double> noise(0.0, 5e-6);  // dT's quantisation, differenced
  const std::vector<Vector3d> hand = hand_sweep(2000, 21);
  for (const double f : {0.15, 0.4}) {
    for (const double start_hz : {0.1, 0.6}) {
      for (const bool moving : {false, true}) {
        TissueMotionConfig config;
        config.initial_frequency_hz = start_hz;
        TissueMotionEstimator e(paper_initial_J(), config);
        BroydenEstimator broyden(paper_initial_J());
        Breathing b;
        b.frequency_hz = f;
        b.amplitude_m = Vector3d(0.3e-3, 0.0, 0.4e-3);  // 0.5 mm
        b.drift_m_s = Vector3d(2e-5, 0.0, -1e-5);       // creep
        for (int k = 1; k <= 2000; ++k) {
          const double t = k * kDt;
          const Vector3d dW = moving ? hand[static_cast<std::size_t>(k - 1)] : Vector3d::Zero();
          const Vector3d dT = coupled_J() * dW + b.at(t) - b.at(t - kDt) +
                              Vector3d(noise(noise_rng), noise(noise_rng), noise(noise_rng));
          e.update(dW, dT);
          broyden.update(dW, dT);
        }
        EXPECT_NEAR(e.breathing_frequency_hz(), f, 0.02) << f << " from " << start_hz << (moving ? " moving" : " still");
        if (moving) {
          const auto lateral_error = [](const Matrix3d& J) {
            return (J - coupled_J()).col(0).norm() + (J - coupled_J()).col(2).norm();
          };
          EXPECT_LT(lateral_error(e.J()), 0.05) << f;
          EXPECT_LT(lateral_error(e.J()), 0.5 * lateral_error(broyden.J())) << f;
        }
      }
    }
  }
}

TEST(TissueMotion, LongHostileRunStaysFiniteAndPositive) {
  // 200 000 samples (33 min): moves, stills, NaN, Inf, 1e300, 5 cm jumps,
  // a breathing that changes frequency: P stays symmetric positive
  // semi-definite, J within the guard, f within the band.
  TissueMotionEstimator e(paper_initial_J());
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> kind(0, 99);
  std::normal_distribution<double> noise(0.0, 5e-6);
  Breathing b;
  for (int k = 1; k <= 200000; ++k) {
    b.frequency_hz = k < 100000 ? 0.2 : 0.35;
    Vector3d dW = kind(rng) < 50 ? random_step(rng) : Vector3d::Zero();
    Vector3d dT = coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt) + Vector3d(noise(rng), noise(rng), noise(rng));
    switch (kind(rng)) {
      case 0: dW.x() = kNaN; break;
      case 1: dT.z() = -kInf; break;
      case 2: dW.y() = 1e300; break;
      case 3: dT = Vector3d(0.05, -0.05, 0.05); break;  // a 9 cm jump: the plausibility gate
      case 4: dT.y() += 3e-3; break;                       // 3 mm: the gate too
      default: break;
    }
    e.update(dW, dT);
  }
  const auto& P = e.covariance();
  EXPECT_TRUE(P.allFinite());
  EXPECT_EQ(P, P.transpose());
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<TissueMotionEstimator::Matrix6d>(P).eigenvalues().minCoeff(), -1e-15);
  EXPECT_TRUE(e.J().allFinite());
  EXPECT_LT((e.J() - coupled_J()).cwiseAbs().maxCoeff(), 0.05);
  EXPECT_NEAR(e.breathing_frequency_hz(), 0.35, 0.02);
  EXPECT_GT(e.health().rejected, 9000u);  // 5 % of the samples are glitches
}

TEST(TissueMotion, NoBreathingNoFrequency) {
  // The encoders' noise alone (on the positions, so differenced in dT), the
  // robot still: the bank's peak never rises above what noise explains and
  // f stays where it started. Moving (from the true J): no breathing grows.
  // (Moving from a far J, J's error along the motion leaks into the bank
  // until J has converged: docs/estimation.md, limits.)
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0.0, 3.5e-6);
  const std::vector<Vector3d> hand = hand_sweep(3000, 4);
  for (const bool moving : {false, true}) {
    TissueMotionConfig config;
    config.initial_frequency_hz = 0.37;
    TissueMotionEstimator e(moving ? coupled_J() : paper_initial_J(), config);
    double max_power = 0.0;
    Vector3d previous_noise = Vector3d::Zero();
    for (int k = 0; k < 3000; ++k) {
      const Vector3d dW = moving ? hand[static_cast<std::size_t>(k)] : Vector3d::Zero();
      const Vector3d position_noise(noise(rng), noise(rng), noise(rng));
      e.update(dW, coupled_J() * dW + position_noise - previous_noise);
      previous_noise = position_noise;
      for (int j = 0; j < e.frequency_bins(); ++j) max_power = std::max(max_power, e.bin_power(j));
    }
    if (!moving) {
      EXPECT_EQ(e.breathing_frequency_hz(), 0.37);
      EXPECT_GT(max_power, 0.0);
      EXPECT_LT(max_power, 30.0 * 5e-6 * 5e-6);
    } else {
      // J's own uncertainty along the motion (J_change_per_m) can lift a
      // noise peak to the detection level: f may move, but no breathing
      // grows from it and J stays put.
      EXPECT_LT(max_power, 100.0 * 5e-6 * 5e-6);
      EXPECT_LT((e.J() - coupled_J()).cwiseAbs().maxCoeff(), 0.01);
    }
    EXPECT_LT(e.tissue_motion().I_breathing_amplitude_m.norm(), 40e-6) << (moving ? "moving" : "still");
  }
}

TEST(TissueMotion, DetectionLevel) {
  // Robot still, 20 s, the tip quantised in 12 um steps: a 50 um breathing
  // is found at every frequency tried, a 10 um one at none (f stays put).
  for (const double amplitude_m : {50e-6, 10e-6}) {
    int found = 0;
    for (int i = 0; i < 6; ++i) {
      const double f = 0.15 + 0.05 * i;
      TissueMotionConfig config;
      config.initial_frequency_hz = f < 0.35 ? 0.6 : 0.1;
      TissueMotionEstimator e(paper_initial_J(), config);
      const auto tip = [&](int k) {
        const double q = 12e-6;
        return Vector3d(std::round((amplitude_m * std::sin(2 * EIGEN_PI * f * k * kDt + i) + 0.3 * q) / q) * q,
                        std::round(0.25 / q) * q, std::round(0.7 * q / q) * q);
      };
      for (int k = 1; k <= 2000; ++k) e.update(Vector3d::Zero(), tip(k) - tip(k - 1));
      if (std::abs(e.breathing_frequency_hz() - f) <= 0.02) ++found;
      if (amplitude_m < 20e-6) {
        EXPECT_EQ(e.breathing_frequency_hz(), config.initial_frequency_hz) << f;
      }
    }
    EXPECT_EQ(found, amplitude_m > 20e-6 ? 6 : 0) << amplitude_m;
  }
}

TEST(TissueMotion, OnlyTheExcitedDirectionsOfJLearn) {
  // From a fresh start, a motion along x teaches J's first column only; a
  // still robot teaches the tissue states and leaves J alone.
  TissueMotionEstimator e(paper_initial_J());
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> step(-2e-3, 2e-3);
  const Breathing b;
  for (int k = 1; k <= 500; ++k) {
    const Vector3d dW(step(rng), 0.0, 0.0);
    e.update(dW, coupled_J() * dW + b.at(k * kDt) - b.at((k - 1) * kDt));
  }
  EXPECT_LT((e.J().col(0) - coupled_J().col(0)).norm(), 2e-3);
  EXPECT_EQ(e.J().col(1), paper_initial_J().col(1));
  EXPECT_EQ(e.J().col(2), paper_initial_J().col(2));
  // J's covariance stays diagonal in y and z: no windup, no spurious correlation.
  EXPECT_EQ(e.covariance()(1, 2), 0.0);
  EXPECT_LE(e.covariance()(1, 1), 0.05 * 0.05);
  EXPECT_LE(e.covariance()(2, 2), 0.3 * 0.3);
  const Matrix3d J_learned = e.J();
  const std::uint64_t skipped = e.health().skipped;  // the x steps below r_eps
  for (int k = 501; k <= 1000; ++k) e.update(Vector3d::Zero(), b.at(k * kDt) - b.at((k - 1) * kDt));
  EXPECT_EQ(e.J(), J_learned);
  EXPECT_EQ(e.health().skipped, skipped + 500u);
  EXPECT_LT((e.tissue_motion().I_breathing_m - b.at(1000 * kDt)).norm(), 0.05 * b.amplitude_m.norm());
}

}  // namespace
}  // namespace freewrist
