// Google Benchmark: kinematics, dynamics and the control tick in C++.
// Run: build/cmake/bench/bench_core
#include <benchmark/benchmark.h>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/hal/scripted_backend.hpp"
#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace {

using freewrist::Kinematics;

void BM_WristPosition(benchmark::State& state) {
  Kinematics kin{freewrist::ApolloModel{}};
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.wrist_position(q));
  }
}
BENCHMARK(BM_WristPosition);

void BM_TipPosition(benchmark::State& state) {
  Kinematics kin{freewrist::ApolloModel{}};
  freewrist::Vector6d q = freewrist::NominalPose::joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.tip_position(q));
  }
}
BENCHMARK(BM_TipPosition);

void BM_WristJacobian(benchmark::State& state) {
  Kinematics kin{freewrist::ApolloModel{}};
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.wrist_jacobian(q));
  }
}
BENCHMARK(BM_WristJacobian);

void BM_GravityTorque(benchmark::State& state) {
  Kinematics kin{freewrist::ApolloModel{}};
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.gravity_torque(q));
  }
}
BENCHMARK(BM_GravityTorque);

void BM_MassMatrix(benchmark::State& state) {
  Kinematics kin{freewrist::ApolloModel{}};
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.mass_matrix(q));
  }
}
BENCHMARK(BM_MassMatrix);

void BM_TickScriptedBackend(benchmark::State& state) {
  freewrist::ScriptedBackend backend;
  freewrist::Supervisor supervisor(backend, freewrist::ApolloModel{}, freewrist::ControllerConfig{});
  supervisor.enable(0.0);
  double t = 0.0;
  for (auto _ : state) benchmark::DoNotOptimize(supervisor.tick(t += 1e-3));
}
BENCHMARK(BM_TickScriptedBackend);

void BM_TickSimBackend(benchmark::State& state) {
  freewrist::SimBackend backend{freewrist::SimBackendConfig{}};
  freewrist::Supervisor supervisor(backend, freewrist::ApolloModel{}, freewrist::ControllerConfig{});
  supervisor.enable(0.0);
  double t = 0.0;
  for (auto _ : state) benchmark::DoNotOptimize(supervisor.tick(t += 1e-3));
}
BENCHMARK(BM_TickSimBackend);

}  // namespace

BENCHMARK_MAIN();
