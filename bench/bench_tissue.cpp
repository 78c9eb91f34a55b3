// Cost of the orifice simulator's equilibrium solve, per built-in scenario:
//   warm  - evaluate() at 1 kHz along a moving W (5 cm/s peak), warm-started
//           from the previous tick's axis: what SimBackend pays every step
//           (advance + Newton on the sphere + commit + friction);
//   cold  - equilibrium() from an axis 20 deg away from the answer.
// The scenarios are the built-in files (python/freewrist/scenarios/data/*.toml).
// Counters: iters = mean Newton iterations per solve.
//
//   cmake --build <build> --target bench_tissue && <build>/bench/bench_tissue
#include <benchmark/benchmark.h>

#include <cmath>
#include <functional>
#include <memory>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/sim/scenario_file.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {


struct Frame {
  Eigen::Vector3d W0, axis0, origin;
  Eigen::Matrix3d R_OP;  // columns: x_P, y_P (the canal), z_P
  Frame() {
    Kinematics kin{ApolloModel{}};
    W0 = kin.wrist_position(NominalPose::active_joints_rad());
    axis0 = NominalPose::probe_axis_in_base();
    R_OP.col(1) = axis0;
    R_OP.col(2) = Eigen::Vector3d::UnitZ();
    R_OP.col(0) = axis0.cross(Eigen::Vector3d::UnitZ());
    origin = W0 + NominalPose::kWristToOrificeM * axis0;
  }
  Eigen::Vector3d vector(double x, double y, double z) const { return R_OP * Eigen::Vector3d(x, y, z); }
};

const Frame& frame() {
  static const Frame f;
  return f;
}

// The environments of the built-in scenario files, read by the same C++
// loader as Python and freewrist-rt (sim/scenario_file.hpp).
std::shared_ptr<WristEnvironment> scenario(const char* name) {
  return load_scenario_file(resolve_scenario_file(name, {FREEWRIST_SCENARIO_DIR})).environment;
}
std::shared_ptr<WristEnvironment> free_space() { return scenario("free_space"); }
std::shared_ptr<WristEnvironment> trocar() { return scenario("trocar"); }
std::shared_ptr<WristEnvironment> foam_phantom() { return scenario("foam_phantom"); }
std::shared_ptr<WristEnvironment> vagina() { return scenario("vagina"); }
std::shared_ptr<WristEnvironment> rectum() { return scenario("rectum"); }

// W at 1 kHz: a gynecological-sweep-like motion, 2 cm lateral, 1 cm vertical,
// 5 mm axial (peak speed ~ 5 cm/s).
Eigen::Vector3d wrist_at(long k) {
  const Frame& f = frame();
  const double t = 1e-3 * static_cast<double>(k % 20000);
  return f.W0 + f.vector(0.02 * std::sin(2 * kPi * 0.4 * t), 0.005 * std::sin(2 * kPi * 0.2 * t),
                         0.01 * std::sin(2 * kPi * 0.3 * t));
}

void BM_TissueWarm(benchmark::State& state, std::shared_ptr<WristEnvironment> (*make)()) {
  auto env = make();
  auto* tissue = dynamic_cast<TissueEnvironment*>(env.get());
  EnvironmentSample sample;
  Eigen::Vector3d axis = frame().axis0;
  long k = 0;
  double iterations = 0.0;
  int failures = 0;
  for (auto _ : state) {
    const EnvironmentStatus status = env->evaluate(1e-3 * static_cast<double>(k), wrist_at(k), axis, sample);
    failures += status != EnvironmentStatus::kOk;
    axis = sample.O_probe_axis;
    if (tissue) iterations += tissue->last_equilibrium().iterations;
    benchmark::DoNotOptimize(sample);
    ++k;
  }
  state.counters["iters"] = benchmark::Counter(iterations, benchmark::Counter::kAvgIterations);
  state.counters["failures"] = failures;
}

void BM_TissueCold(benchmark::State& state, std::shared_ptr<WristEnvironment> (*make)()) {
  auto env = make();
  auto* tissue = dynamic_cast<TissueEnvironment*>(env.get());
  const Frame& f = frame();
  // 20 degrees off the nominal axis.
  const Eigen::Vector3d guess = std::cos(0.35) * f.axis0 + std::sin(0.35) * f.vector(0.6, 0.0, 0.8);
  long k = 0;
  double iterations = 0.0;
  int failures = 0;
  EnvironmentSample sample;
  TissueEquilibrium eq;
  for (auto _ : state) {
    const Eigen::Vector3d W = wrist_at(k * 37);
    EnvironmentStatus status;
    if (tissue) {
      status = tissue->equilibrium(W, guess, eq);
      iterations += eq.iterations;
      benchmark::DoNotOptimize(eq);
    } else {
      status = env->evaluate(0.0, W, guess, sample);
      benchmark::DoNotOptimize(sample);
    }
    failures += status != EnvironmentStatus::kOk;
    ++k;
  }
  state.counters["iters"] = benchmark::Counter(iterations, benchmark::Counter::kAvgIterations);
  state.counters["failures"] = failures;
}

BENCHMARK_CAPTURE(BM_TissueWarm, free_space, free_space);
BENCHMARK_CAPTURE(BM_TissueWarm, trocar, trocar);
BENCHMARK_CAPTURE(BM_TissueWarm, foam_phantom, foam_phantom);
BENCHMARK_CAPTURE(BM_TissueWarm, vagina, vagina);
BENCHMARK_CAPTURE(BM_TissueWarm, rectum, rectum);
BENCHMARK_CAPTURE(BM_TissueCold, free_space, free_space);
BENCHMARK_CAPTURE(BM_TissueCold, trocar, trocar);
BENCHMARK_CAPTURE(BM_TissueCold, foam_phantom, foam_phantom);
BENCHMARK_CAPTURE(BM_TissueCold, vagina, vagina);
BENCHMARK_CAPTURE(BM_TissueCold, rectum, rectum);

}  // namespace
}  // namespace freewrist

BENCHMARK_MAIN();
