// The full simulated 1 kHz closed loop in C++ (backend physics, tissue,
// supervisor, estimator every 10 ticks), in simulated seconds per wall second,
// against the same session in free space without an estimator (the reference,
// measured in the same run). Run: build/cmake/bench/bench_session
#include <benchmark/benchmark.h>

#include <memory>

#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/sim/sim_session.hpp"
#include "freewrist/sim/scenario_file.hpp"
#include "freewrist/sim/tissue.hpp"

#include "fixtures.hpp"

namespace {

using namespace freewrist;

void run_session(benchmark::State& state, std::shared_ptr<WristEnvironment> env, bool with_estimator, bool moving) {
  SimSession session(SimBackendConfig{}, ApolloModel{}, ControllerConfig{}, env);
  session.enable();
  auto broyden = std::make_shared<BroydenEstimator>(Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal());
  if (with_estimator) session.supervisor().attach_estimator(broyden);
  if (moving) session.supervisor().request_mode(Mode::kAdjustment);
  constexpr Eigen::Index kTicks = 1000;  // one simulated second per iteration
  Trajectory out;
  out.resize(kTicks);
  const MatrixX3dRowMajor keep(0, 3);
  double sign = 1.0;
  for (auto _ : state) {
    if (moving) {
      session.supervisor().set_wrist_goal(session.supervisor().last_tick().O_W + Eigen::Vector3d(0, 0.005 * sign, 0));
      sign = -sign;
    }
    session.run_into(kTicks, keep, out, 0);
    benchmark::DoNotOptimize(out.tau_command.data());
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                          benchmark::Counter::kIsRate);
}

void BM_SessionFreeSpaceNoEstimator(benchmark::State& state) { run_session(state, nullptr, false, true); }
BENCHMARK(BM_SessionFreeSpaceNoEstimator)->Unit(benchmark::kMillisecond);

void BM_SessionTissueWithEstimator(benchmark::State& state) { run_session(state, bench::two_rings(), true, true); }
BENCHMARK(BM_SessionTissueWithEstimator)->Unit(benchmark::kMillisecond);

// The vagina scenario file (two anisotropic wall rings with creep, the cervix
// with its barrier, the probe's weight, shaft friction, breathing).
void BM_SessionVaginaScenarioWithEstimator(benchmark::State& state) {
  run_session(state, load_scenario_file(resolve_scenario_file("vagina", {FREEWRIST_SCENARIO_DIR})).environment, true,
              true);
}
BENCHMARK(BM_SessionVaginaScenarioWithEstimator)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
