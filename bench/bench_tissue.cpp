// Cost of the orifice simulator's equilibrium solve, per built-in scenario:
//   warm  - evaluate() at 1 kHz along a moving W (5 cm/s peak), warm-started
//           from the previous tick's axis: what SimBackend pays every step
//           (advance + Newton on the sphere + commit + friction);
//   cold  - equilibrium() from an axis 20 deg away from the answer.
// The scenarios mirror python/freewrist/scenarios/data/*.toml at the nominal
// pose (the C++ side has no TOML reader); keep them in step.
// Counters: iters = mean Newton iterations per solve.
//
//   cmake --build <build> --target bench_tissue && <build>/bench/bench_tissue
#include <benchmark/benchmark.h>

#include <cmath>
#include <functional>
#include <memory>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

constexpr double kPi = 3.14159265358979323846;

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
  Eigen::Vector3d point(double x, double y, double z) const { return origin + R_OP * Eigen::Vector3d(x, y, z); }
  Eigen::Vector3d vector(double x, double y, double z) const { return R_OP * Eigen::Vector3d(x, y, z); }
  // diag(kx, ky, kz) in P, principal axes turned by angle (x towards z).
  Eigen::Matrix3d stiffness(double kx, double ky, double kz, double angle_deg = 0.0) const {
    const double a = angle_deg * kPi / 180.0;
    Eigen::Matrix3d R;
    R << std::cos(a), 0.0, -std::sin(a), 0.0, 1.0, 0.0, std::sin(a), 0.0, std::cos(a);
    const Eigen::Matrix3d K_P = R * Eigen::Vector3d(kx, ky, kz).asDiagonal() * R.transpose();
    return R_OP * K_P * R_OP.transpose();
  }
};

const Frame& frame() {
  static const Frame f;
  return f;
}

RingConfig ring(const char* name, const Eigen::Vector3d& A, const Eigen::Matrix3d& K, double tau, double fraction,
                double drift, const Eigen::Vector3d& breathing) {
  RingConfig c;
  c.name = name;
  c.anchor.rest_point_m = A;
  c.law.stiffness_n_m = K;
  c.anchor.creep.time_constant_s = tau;
  c.anchor.creep.fraction = fraction;
  if (drift > 0.0) c.anchor.creep.max_drift_m = drift;
  c.anchor.motion.amplitude_m = breathing;
  c.anchor.motion.frequency_hz = breathing.isZero() ? 0.0 : 0.25;
  return c;
}

void add_weight(TissueEnvironment& env) {
  ProbeWeightConfig w;
  w.mass_kg = 0.25;
  w.com_distance_m = 0.08;
  env.add_probe_weight(w);
}

std::shared_ptr<WristEnvironment> free_space() { return std::make_shared<FreeSpaceEnvironment>(frame().axis0); }

std::shared_ptr<WristEnvironment> trocar() {
  TissueEnvironmentConfig config;
  config.friction.coulomb_n = 1.0;
  auto env = std::make_shared<TissueEnvironment>(config);
  TrocarConfig t;
  t.fulcrum_m = frame().origin;
  env->set_trocar(t);
  return env;
}

std::shared_ptr<WristEnvironment> foam_phantom() {
  const Frame& f = frame();
  TissueEnvironmentConfig config;
  config.friction.coulomb_n = 0.5;
  config.friction.normal_coefficient = 0.1;
  auto env = std::make_shared<TissueEnvironment>(config);
  for (const double y : {-0.02, 0.02}) {
    RingConfig c = ring("face", f.point(0, y, 0), f.stiffness(400, 0, 400), 15.0, 0.25, 0.01, Eigen::Vector3d::Zero());
    c.law.stiffening_length_m = 0.01;
    env->add_ring(c);
  }
  add_weight(*env);
  return env;
}

std::shared_ptr<WristEnvironment> vagina() {
  const Frame& f = frame();
  TissueEnvironmentConfig config;
  config.friction.coulomb_n = 0.3;
  config.friction.normal_coefficient = 0.05;
  auto env = std::make_shared<TissueEnvironment>(config);
  const Eigen::Vector3d breathing = f.vector(0.0, 0.001, 0.0015);
  env->add_ring(ring("introitus", f.point(0, 0, 0), f.stiffness(900, 0, 300, 20), 30.0, 0.6, 0.02, 0.2 * breathing));
  env->add_ring(ring("mid_canal", f.point(0, 0.025, 0), f.stiffness(500, 0, 200, -15), 30.0, 0.6, 0.02,
                     0.5 * breathing));
  PointContactConfig cervix;
  cervix.name = "cervix";
  cervix.anchor.rest_point_m = f.point(0, 0.05, 0);
  cervix.law.stiffness_n_m = 300.0 * Eigen::Matrix3d::Identity();
  cervix.law.barrier_radius_m = 0.01;
  cervix.law.barrier_stiffness_n_m = 2e4;
  cervix.law.barrier_axis = f.axis0;
  cervix.anchor.creep.time_constant_s = 60.0;
  cervix.anchor.creep.fraction = 0.3;
  cervix.anchor.creep.max_drift_m = 0.01;
  cervix.anchor.motion.amplitude_m = breathing;
  cervix.anchor.motion.frequency_hz = 0.25;
  env->add_point_contact(cervix);
  add_weight(*env);
  return env;
}

std::shared_ptr<WristEnvironment> rectum() {
  const Frame& f = frame();
  TissueEnvironmentConfig config;
  config.friction.coulomb_n = 0.5;
  config.friction.normal_coefficient = 0.05;
  auto env = std::make_shared<TissueEnvironment>(config);
  const Eigen::Vector3d breathing = f.vector(0.0, 0.0005, 0.001);
  env->add_ring(ring("anal_sphincter", f.point(0, 0, 0), f.stiffness(1500, 0, 1200), 20.0, 0.7, 0.02,
                     0.2 * breathing));
  env->add_ring(ring("anorectal_junction", f.point(0, 0.03, 0), f.stiffness(500, 0, 800, -8), 20.0, 0.5, 0.02,
                     0.5 * breathing));
  PointContactConfig prostate;
  prostate.name = "prostate";
  prostate.anchor.rest_point_m = f.point(0, 0.05, 0);
  prostate.law.stiffness_n_m = f.stiffness(100, 50, 250);
  prostate.law.barrier_radius_m = 0.02;
  prostate.law.barrier_stiffness_n_m = 1e4;
  prostate.anchor.motion.amplitude_m = breathing;
  prostate.anchor.motion.frequency_hz = 0.25;
  env->add_point_contact(prostate);
  add_weight(*env);
  return env;
}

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
