// ns per update of every estimator of J, and samples per second of the batch
// reconstruction. Targets (a later issue): Broyden update <= 100 ns, batch
// reconstruction >= 10 M samples/s (bench/report.py prints them with the others).
//
//   bench_estimation                       # everything
//   bench_estimation --benchmark_filter=Update
// The "items_per_second" column of the Reconstruct benchmarks is samples/s.
// bench/bench_estimation.py compares the batch call with the NumPy reference.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <memory>
#include <random>
#include <vector>

#include "freewrist/estimation/estimation.hpp"

namespace freewrist {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr std::size_t kRing = 4096;  // precomputed samples, cycled

Matrix3d J_init() { return Vector3d(-0.15, 1.0, -0.15).asDiagonal(); }

Matrix3d J_true() {
  Matrix3d J;
  J << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
  return J;
}

struct Samples {
  std::vector<Vector3d> dW, dT;  // deltas, persistently exciting, 10 um noise
  std::vector<Vector3d> W, T;    // absolute samples of a probe through a pivot (fulcrum)
};

const Samples& samples() {
  static const Samples s = [] {
    Samples out;
    std::mt19937 rng(1);
    std::normal_distribution<double> step(0.0, 1e-3), noise(0.0, 1e-5);
    std::uniform_real_distribution<double> lateral(-0.02, 0.02);
    const Vector3d pivot(0.0, 0.2, 0.0);
    for (std::size_t k = 0; k < kRing; ++k) {
      const Vector3d dW(step(rng), step(rng), step(rng));
      out.dW.push_back(dW);
      out.dT.push_back(J_true() * dW + Vector3d(noise(rng), noise(rng), noise(rng)));
      const Vector3d W(lateral(rng), 0.3 * lateral(rng), lateral(rng));
      out.W.push_back(W);
      out.T.push_back(W + 0.25 * (pivot - W).normalized());
    }
    return out;
  }();
  return s;
}

template <class E>
void run_updates(benchmark::State& state, E& estimator) {
  const Samples& s = samples();
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(estimator.update(s.dW[k], s.dT[k]));
    benchmark::ClobberMemory();
    k = (k + 1) & (kRing - 1);
  }
  state.counters["reverted"] = static_cast<double>(estimator.health().reverted);
}

void BM_Update_Fixed(benchmark::State& state) {
  FixedEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_Alam(benchmark::State& state) {
  AdaptiveLeverArmEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_AlamWindow20(benchmark::State& state) {
  AdaptiveLeverArmEstimator e(J_init(), 0.6, 1e-4, 20);
  run_updates(state, e);
}
void BM_Update_Broyden(benchmark::State& state) {
  BroydenEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_BroydenViaInterface(benchmark::State& state) {
  // What a controller does: a virtual call through the interface.
  std::unique_ptr<JacobianEstimator> e = std::make_unique<BroydenEstimator>(J_init());
  run_updates(state, *e);
}
void BM_Update_Rls(benchmark::State& state) {
  RlsEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_Kalman(benchmark::State& state) {
  KalmanEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_LeakyBroyden(benchmark::State& state) {
  LeakyBroydenEstimator e(J_init());
  run_updates(state, e);
}
void BM_Update_TissueMotion(benchmark::State& state) {
  // Every 10th call closes a block of the frequency bank (51 fits): the mean.
  TissueMotionEstimator e(J_init());
  run_updates(state, e);
}
void BM_UpdateAbsolute_Fulcrum(benchmark::State& state) {
  FulcrumEstimator e(J_init(), static_cast<int>(state.range(0)));
  const Samples& s = samples();
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(e.update_absolute(s.W[k], s.T[k]));
    benchmark::ClobberMemory();
    k = (k + 1) & (kRing - 1);
  }
}
void BM_SafeInverse(benchmark::State& state) {
  BroydenEstimator e(J_true());
  for (auto _ : state) benchmark::DoNotOptimize(e.safe_inverse());
}

BENCHMARK(BM_Update_Fixed);
BENCHMARK(BM_Update_Alam);
BENCHMARK(BM_Update_AlamWindow20);
BENCHMARK(BM_Update_Broyden);
BENCHMARK(BM_Update_BroydenViaInterface);
BENCHMARK(BM_Update_Rls);
BENCHMARK(BM_Update_Kalman);
BENCHMARK(BM_Update_LeakyBroyden);
BENCHMARK(BM_Update_TissueMotion);
BENCHMARK(BM_UpdateAbsolute_Fulcrum)->Arg(50);
BENCHMARK(BM_SafeInverse);

// ------------------------------------------------------------------ batch reconstruction

struct Log {
  MatrixX3dRowMajor W, T;
};

const Log& log_of(Eigen::Index n) {
  static Log log;
  if (log.W.rows() != n) {
    log.W.resize(n, 3);
    log.T.resize(n, 3);
    std::mt19937 rng(2);
    std::normal_distribution<double> step(0.0, 1e-3);
    Vector3d w = Vector3d::Zero();
    for (Eigen::Index k = 0; k < n; ++k) {
      w += Vector3d(step(rng), step(rng), step(rng));
      log.W.row(k) = w.transpose();
      log.T.row(k) = (J_true() * w + Vector3d(0.0, 0.25, 0.0)).transpose();
    }
  }
  return log;
}

template <class E>
void run_reconstruction(benchmark::State& state, E& estimator) {
  const Log& log = log_of(state.range(0));
  Reconstruction out;
  out.resize(state.range(0));
  reconstruct_into(estimator, log.W, log.T, out);  // first touch of the result outside the timing (steady state)
  for (auto _ : state) {
    reconstruct_into(estimator, log.W, log.T, out);
    benchmark::DoNotOptimize(out.T_rec.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}

void BM_Reconstruct_Fixed(benchmark::State& state) {
  FixedEstimator e(J_init());
  run_reconstruction(state, e);
}
void BM_Reconstruct_Alam(benchmark::State& state) {
  AdaptiveLeverArmEstimator e(J_init());
  run_reconstruction(state, e);
}
void BM_Reconstruct_Broyden(benchmark::State& state) {
  BroydenEstimator e(J_init());
  run_reconstruction(state, e);
}
void BM_Reconstruct_Rls(benchmark::State& state) {
  RlsEstimator e(J_init());
  run_reconstruction(state, e);
}
void BM_Reconstruct_Kalman(benchmark::State& state) {
  KalmanEstimator e(J_init());
  run_reconstruction(state, e);
}

constexpr int kBatch = 1 << 20;  // about one million samples (2.9 hours at 100 Hz)
BENCHMARK(BM_Reconstruct_Fixed)->Arg(4096)->Arg(kBatch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Reconstruct_Alam)->Arg(kBatch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Reconstruct_Broyden)->Arg(4096)->Arg(kBatch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Reconstruct_Rls)->Arg(kBatch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Reconstruct_Kalman)->Arg(kBatch)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace freewrist

BENCHMARK_MAIN();
