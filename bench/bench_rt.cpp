// The figures of the benchmark table (docs/benchmarks.md) that the other benchmarks do not give:
//   - the distribution of one control tick timed tick by tick in C++
//     (median, p99, p99.9 as counters, in ns): the controller alone on a
//     ScriptedBackend, the same with each estimator attached and the arm
//     moving (ControllerEstimator/<name>), and the full simulated tick
//     (physics + tissue + Broyden);
//   - KDL's own solvers on the chains Kinematics is built from (the implementation
//     before the fixed-size recursions, for the before/after ratio);
//   - the plant's combined dynamics() against the four separate calls, and
//     the tick's one-pass kinematics() against its four calls;
//   - batch reconstruction into a fresh result each call (what the Python
//     binding does: ~170 MB allocated and first touched per million samples)
//     against a reused one.
// Run: build/cmake/bench/bench_rt  (bench/report.py runs it with the others).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include "freewrist/estimation/estimation.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/hal/scripted_backend.hpp"
#include "freewrist/sim/session_setup.hpp"
#include "freewrist/sim/sim_session.hpp"
#include "freewrist/rt/latency_histogram.hpp"
#include "freewrist/rt/tick_timing.hpp"
#include "freewrist/sim/tissue.hpp"

#include "fixtures.hpp"
#include "kdl_chains.hpp"

namespace {

using namespace freewrist;

void report_distribution(benchmark::State& state, const Eigen::VectorXd& durations) {
  const LatencySummary s = summarize_durations(durations);
  state.counters["median_ns"] = s.p50_ns;
  state.counters["p99_ns"] = s.p99_ns;
  state.counters["p999_ns"] = s.p999_ns;
  state.counters["max_ns"] = s.max_ns;
}

constexpr Eigen::Index kTimedTicks = 200000;

void BM_TickDistribution_Controller(benchmark::State& state) {
  // The controller alone: kinematics, laws, safety filter, on a backend that costs nothing.
  ScriptedBackend backend;
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  supervisor.enable(0.0);
  Eigen::VectorXd warmup(2000), durations(kTimedTicks);
  time_ticks(supervisor, 0.0, 1e-3, warmup);
  for (auto _ : state) time_ticks(supervisor, 2.0, 1e-3, durations);
  report_distribution(state, durations);
}
BENCHMARK(BM_TickDistribution_Controller)->Iterations(1)->Unit(benchmark::kMillisecond);

void BM_TickDistribution_SimulatedTissueEstimator(benchmark::State& state) {
  // The tick as the simulated session runs it: SimBackend physics and the
  // tissue equilibrium inside read(), Broyden every 10 ticks.
  SimSession session(SimBackendConfig{}, ApolloModel{}, ControllerConfig{}, bench::two_rings());
  auto broyden = std::make_shared<BroydenEstimator>(Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal());
  session.supervisor().attach_estimator(broyden);
  session.enable();
  session.supervisor().request_mode(Mode::kFree);
  session.backend().set_external_wrist_force(Eigen::Vector3d(0.0, 0.5, 0.0));
  Eigen::VectorXd warmup(2000), durations(kTimedTicks / 4);
  time_ticks(session.supervisor(), 0.0, 1e-3, warmup);
  for (auto _ : state) time_ticks(session.supervisor(), 2.0, 1e-3, durations);
  report_distribution(state, durations);
}
BENCHMARK(BM_TickDistribution_SimulatedTissueEstimator)->Iterations(1)->Unit(benchmark::kMillisecond);

void BM_TickDistribution_ControllerEstimator(benchmark::State& state, const std::string& name) {
  // The controller with an estimator attached (updated every 10th tick): the
  // arm moved by hand in FREE (scripted joint circles of 0.05 rad at 0.3 Hz),
  // so that every update has a sample to use. The median is a tick without
  // an update; p99 shows the ticks that run one (and the tissue-motion bank,
  // every 100th tick, lies above p99).
  ScriptedBackend backend;
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  std::unique_ptr<JacobianEstimator> estimator =
      name == "none" ? nullptr : make_estimator(name, Eigen::Vector3d(-0.15, 1.0, -0.15).asDiagonal());
  if (estimator) supervisor.attach_estimator(estimator.get());
  supervisor.enable(0.0);
  supervisor.request_mode(Mode::kFree);
  const Eigen::Vector3d q0 = backend.scripted_state.q_active;
  Eigen::VectorXd durations(kTimedTicks), update_durations(kTimedTicks);
  Eigen::Index updates = 0;
  const auto calls = [&] {
    if (!estimator) return std::uint64_t{0};
    const EstimatorHealth h = estimator->health();
    return h.updates_applied + h.skipped + h.rejected + h.reverted + h.primed;
  };
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    for (Eigen::Index k = -2000; k < kTimedTicks; ++k) {  // 2 s of warm-up
      const double t = 1e-3 * static_cast<double>(k + 2001);
      const double phase = 2.0 * kPi * 0.3 * t;
      backend.scripted_state.q_active =
          q0 + 0.05 * Eigen::Vector3d(std::sin(phase), 1.0 - std::cos(phase), 0.3 * std::sin(2 * phase));
      const std::uint64_t calls_before = calls();
      const Clock::time_point start = Clock::now();
      supervisor.tick(t);
      const Clock::time_point stop = Clock::now();
      if (k < 0) continue;
      durations(k) = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(stop - start).count());
      if (calls() != calls_before) update_durations(updates++) = durations(k);
    }
  }
  report_distribution(state, durations);
  // The ticks that ran an update alone (one in ten).
  if (updates > 0) state.counters["update_tick_median_ns"] = summarize_durations(update_durations.head(updates)).p50_ns;
  state.counters["mean_ns"] = durations.mean();
  state.counters["estimator_updates"] = estimator ? static_cast<double>(estimator->health().updates_applied) : 0.0;
  state.counters["fault"] = supervisor.mode() == Mode::kFault ? 1.0 : 0.0;
}

// ---------------------------------------------------------------- KDL's solvers (the reference)

struct KdlOnOurChain {
  Kinematics kin{ApolloModel{}};
  KDL::Chain arm{apollo_arm_chain(kin.model())}, full{apollo_full_chain(kin.model())};  // before the solvers
  KDL::ChainFkSolverPos_recursive arm_fk{arm}, full_fk{full};
  KDL::ChainJntToJacSolver jacobian{arm};
  KDL::ChainDynParam dynamics{arm, KDL::Vector(0.0, 0.0, -9.81)};
  KDL::JntArray q3{3}, qd3{3}, q6{6}, torque{3};
  KDL::Jacobian J{3};
  KDL::JntSpaceInertiaMatrix M{3};
  KDL::Frame frame;
  KdlOnOurChain() {
    const Vector6d q = NominalPose::joints_rad();
    for (unsigned i = 0; i < 3; ++i) {
      q3(i) = q(i);
      qd3(i) = 0.1 * (i + 1);
    }
    for (unsigned i = 0; i < 6; ++i) q6(i) = q(i);
  }
};

void BM_Kdl_WristPosition(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q3(0) += 1e-9;
    k.arm_fk.JntToCart(k.q3, k.frame);
    benchmark::DoNotOptimize(k.frame.p);
  }
}
void BM_Kdl_TipPosition(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q6(0) += 1e-9;
    k.full_fk.JntToCart(k.q6, k.frame);
    benchmark::DoNotOptimize(k.frame.p);
  }
}
void BM_Kdl_WristJacobian(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q3(0) += 1e-9;
    k.jacobian.JntToJac(k.q3, k.J);
    benchmark::DoNotOptimize(k.J.data.data());
  }
}
void BM_Kdl_GravityTorque(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q3(0) += 1e-9;
    k.dynamics.JntToGravity(k.q3, k.torque);
    benchmark::DoNotOptimize(k.torque.data.data());
  }
}
void BM_Kdl_MassMatrix(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q3(0) += 1e-9;
    k.dynamics.JntToMass(k.q3, k.M);
    benchmark::DoNotOptimize(k.M.data.data());
  }
}
void BM_Kdl_CoriolisTorque(benchmark::State& state) {
  KdlOnOurChain k;
  for (auto _ : state) {
    k.q3(0) += 1e-9;
    k.dynamics.JntToCoriolis(k.q3, k.qd3, k.torque);
    benchmark::DoNotOptimize(k.torque.data.data());
  }
}
BENCHMARK(BM_Kdl_WristPosition);
BENCHMARK(BM_Kdl_TipPosition);
BENCHMARK(BM_Kdl_WristJacobian);
BENCHMARK(BM_Kdl_GravityTorque);
BENCHMARK(BM_Kdl_MassMatrix);
BENCHMARK(BM_Kdl_CoriolisTorque);

// ---------------------------------------------------------------- the plant's step

void BM_PlantDynamics_Combined(benchmark::State& state) {
  Kinematics kin{ApolloModel{}};
  Eigen::Vector3d q = NominalPose::active_joints_rad();
  const Eigen::Vector3d qd(0.3, -0.2, 0.1);
  ArmDynamics d;
  for (auto _ : state) {
    q(0) += 1e-9;
    kin.dynamics(q, qd, d);
    benchmark::DoNotOptimize(d.bias_torque.data());
  }
}
void BM_PlantDynamics_FourCalls(benchmark::State& state) {
  Kinematics kin{ApolloModel{}};
  Eigen::Vector3d q = NominalPose::active_joints_rad();
  const Eigen::Vector3d qd(0.3, -0.2, 0.1);
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.mass_matrix(q));
    benchmark::DoNotOptimize(kin.coriolis_torque(q, qd));
    benchmark::DoNotOptimize(kin.gravity_torque(q));
    benchmark::DoNotOptimize(kin.wrist_jacobian(q));
  }
}
BENCHMARK(BM_PlantDynamics_Combined);
BENCHMARK(BM_PlantDynamics_FourCalls);

void BM_TickKinematics_OnePass(benchmark::State& state) {
  Kinematics kin{ApolloModel{}};
  Vector6d q = NominalPose::joints_rad();
  ArmKinematics k;
  for (auto _ : state) {
    q(0) += 1e-9;
    kin.kinematics(q, k);
    benchmark::DoNotOptimize(k.gravity_torque.data());
  }
}
void BM_TickKinematics_FourCalls(benchmark::State& state) {
  // The four separate calls (what Supervisor::update_kinematics made before it used kinematics()).
  Kinematics kin{ApolloModel{}};
  Vector6d q = NominalPose::joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    const Eigen::Vector3d qa = q.head<3>();
    benchmark::DoNotOptimize(kin.wrist_position(qa));
    benchmark::DoNotOptimize(kin.tip_position(q));
    benchmark::DoNotOptimize(kin.wrist_jacobian(qa));
    benchmark::DoNotOptimize(kin.gravity_torque(qa));
  }
}
BENCHMARK(BM_TickKinematics_OnePass);
BENCHMARK(BM_TickKinematics_FourCalls);

// ---------------------------------------------------------------- reconstruction: fresh vs reused result

struct Log {
  MatrixX3dRowMajor W, T;
};

const Log& million() {
  static const Log log = [] {
    Log l;
    const Eigen::Index n = 1 << 20;
    l.W.resize(n, 3);
    l.T.resize(n, 3);
    std::mt19937 rng(2);
    std::normal_distribution<double> step(0.0, 1e-3);
    Eigen::Matrix3d J;
    J << -0.22, 0.02, -0.03, 0.01, 1.0, 0.02, -0.025, 0.01, -0.31;
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    for (Eigen::Index k = 0; k < n; ++k) {
      w += Eigen::Vector3d(step(rng), step(rng), step(rng));
      l.W.row(k) = w.transpose();
      l.T.row(k) = (J * w + Eigen::Vector3d(0.0, 0.25, 0.0)).transpose();
    }
    return l;
  }();
  return log;
}

void BM_ReconstructBroyden_FreshResult(benchmark::State& state) {
  const Log& log = million();
  BroydenEstimator e(Eigen::Vector3d(-0.15, 1.0, -0.15).asDiagonal());
  for (auto _ : state) {
    Reconstruction out;  // allocated and first touched every call
    reconstruct_into(e, log.W, log.T, out);
    benchmark::DoNotOptimize(out.T_rec.data());
  }
  state.SetItemsProcessed(state.iterations() * log.W.rows());
}
void BM_ReconstructBroyden_ReusedResult(benchmark::State& state) {
  const Log& log = million();
  BroydenEstimator e(Eigen::Vector3d(-0.15, 1.0, -0.15).asDiagonal());
  Reconstruction out;
  out.resize(log.W.rows());
  reconstruct_into(e, log.W, log.T, out);  // first touch outside the timing
  for (auto _ : state) {
    reconstruct_into(e, log.W, log.T, out);
    benchmark::DoNotOptimize(out.T_rec.data());
  }
  state.SetItemsProcessed(state.iterations() * log.W.rows());
}
BENCHMARK(BM_ReconstructBroyden_FreshResult)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReconstructBroyden_ReusedResult)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  for (const char* name : {"none", "broyden", "alam", "kalman", "tissue-motion"}) {
    benchmark::RegisterBenchmark((std::string("BM_TickDistribution_ControllerEstimator/") + name).c_str(),
                                 BM_TickDistribution_ControllerEstimator, std::string(name))
        ->Iterations(1)
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
