// The orifice simulator allocates nothing on the 1 kHz path: evaluate(),
// equilibrium(), advance(), reset() and interaction_matrix_fd(), counted over
// many calls for every model, and the full simulated tick with a tissue.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "alloc/alloc_counter.hpp"
#include "freewrist/control/supervisor.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/sim/sim_backend.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

const Eigen::Vector3d kY = Eigen::Vector3d::UnitY();

Eigen::Matrix3d lateral(double kx, double kz) { return Eigen::Vector3d(kx, 0.0, kz).asDiagonal(); }

RingConfig ring(const char* name, double depth, const Eigen::Matrix3d& K) {
  RingConfig c;
  c.name = name;
  c.anchor.rest_point_m = depth * kY;
  c.law.stiffness_n_m = K;
  return c;
}

PointContactConfig cervix() {
  PointContactConfig c;
  c.name = "cervix";
  c.anchor.rest_point_m = 0.25 * kY;
  c.law.stiffness_n_m = 300.0 * Eigen::Matrix3d::Identity();
  c.law.barrier_radius_m = 0.002;  // small: engaged by the motion below
  c.law.barrier_stiffness_n_m = 2e4;
  c.law.barrier_axis = kY;
  return c;
}

struct Model {
  std::string name;
  std::function<std::shared_ptr<TissueEnvironment>()> make;
};

std::vector<Model> models() {
  std::vector<Model> m;
  m.push_back({"empty", [] { return std::make_shared<TissueEnvironment>(); }});
  m.push_back({"single_ring", [] {
                 auto env = std::make_shared<TissueEnvironment>();
                 env->add_ring(ring("ring", 0.2, lateral(500, 500)));
                 return env;
               }});
  m.push_back({"canal_cervix_barrier_weight_friction", [] {
                 auto env = std::make_shared<TissueEnvironment>();
                 env->add_ring(ring("introitus", 0.2, lateral(800, 500)));
                 env->add_ring(ring("deep", 0.247, lateral(400, 250)));  // in its end fade at times
                 env->add_point_contact(cervix());
                 ProbeWeightConfig w;
                 w.mass_kg = 0.25;
                 w.com_distance_m = 0.08;
                 env->add_probe_weight(w);
                 ShaftFrictionConfig f;
                 f.coulomb_n = 0.3;
                 f.normal_coefficient = 0.05;
                 env->set_friction(f);
                 return env;
               }});
  m.push_back({"foam_stiffening_creep_breathing", [] {
                 auto env = std::make_shared<TissueEnvironment>();
                 for (const double depth : {0.18, 0.22}) {
                   RingConfig c = ring("face", depth, lateral(400, 400));
                   c.law.stiffening_length_m = 0.01;
                   c.anchor.creep.time_constant_s = 0.5;  // fast, so that it acts within the count
                   c.anchor.creep.fraction = 0.5;
                   c.anchor.creep.max_drift_m = 0.005;
                   c.anchor.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.002);
                   c.anchor.motion.frequency_hz = 0.25;
                   env->add_ring(c);
                 }
                 return env;
               }});
  m.push_back({"trocar_friction_weight", [] {
                 auto env = std::make_shared<TissueEnvironment>();
                 TrocarConfig t;
                 t.fulcrum_m = 0.2 * kY;
                 t.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.001);
                 t.motion.frequency_hz = 0.25;
                 env->set_trocar(t);
                 ProbeWeightConfig w;
                 w.mass_kg = 0.25;
                 w.com_distance_m = 0.08;
                 env->add_probe_weight(w);
                 ShaftFrictionConfig f;
                 f.coulomb_n = 1.0;
                 env->set_friction(f);
                 return env;
               }});
  return m;
}

// W sweeping a few centimetres (laterally and axially) at 1 kHz.
Eigen::Vector3d wrist_at(int k) {
  const double t = 1e-3 * k;
  return Eigen::Vector3d(0.02 * std::sin(2 * kPi * 0.5 * t), 0.01 * std::sin(2 * kPi * 0.3 * t),
                         0.015 * std::sin(2 * kPi * 0.7 * t));
}

TEST(TissueNoAllocation, EvaluateEquilibriumAdvanceResetAndFdJacobianAllocateNothing) {
  for (const Model& model : models()) {
    auto env = model.make();
    EnvironmentSample sample;
    Eigen::Vector3d axis = kY;
    int k = 0;
    for (; k < 10; ++k) {  // warm-up outside the count
      env->evaluate(1e-3 * k, wrist_at(k), axis, sample);
      axis = sample.O_probe_axis;
    }
    int not_ok = 0;
    testing::AllocationCounter counter;
    for (; k < 10010; ++k) {
      not_ok += env->evaluate(1e-3 * k, wrist_at(k), axis, sample) != EnvironmentStatus::kOk;
      axis = sample.O_probe_axis;
    }
    TissueEquilibrium eq;
    for (int i = 0; i < 100; ++i) env->equilibrium(wrist_at(i), axis, eq);
    env->equilibrium(wrist_at(3), Eigen::Vector3d(1, 1, 1), eq);  // a cold start
    const Eigen::Matrix3d J = interaction_matrix_fd(*env, 0.0, wrist_at(k), axis, 0.25);
    env->advance(20.0);
    env->reset();
    EXPECT_EQ(counter.allocations(), 0u) << model.name;
    EXPECT_EQ(not_ok, 0) << model.name;
    EXPECT_TRUE(J.allFinite()) << model.name;
  }
}

TEST(TissueNoAllocation, SimulatedTicksWithATissueAllocateNothing) {
  auto env = std::make_shared<TissueEnvironment>();
  // Around the nominal pose: W at (0.1915, 0, -0.1393), probe along +x.
  const Eigen::Vector3d W0(0.1915, 0.0, -0.1393);
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
  RingConfig introitus;
  introitus.anchor.rest_point_m = W0 + 0.2 * x;
  introitus.law.stiffness_n_m = Eigen::Vector3d(0.0, 800.0, 500.0).asDiagonal();
  introitus.anchor.creep.time_constant_s = 30.0;
  introitus.anchor.creep.fraction = 0.6;
  env->add_ring(introitus);
  PointContactConfig tip;
  tip.anchor.rest_point_m = W0 + 0.25 * x;
  tip.law.stiffness_n_m = 300.0 * Eigen::Matrix3d::Identity();
  tip.anchor.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.0015);
  tip.anchor.motion.frequency_hz = 0.25;
  env->add_point_contact(tip);
  ShaftFrictionConfig f;
  f.coulomb_n = 0.3;
  env->set_friction(f);

  SimBackend backend{SimBackendConfig{}, env};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  int k = 0;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(10);
  testing::AllocationCounter counter;
  run(2500);  // LOCKED
  ASSERT_EQ(supervisor.request_mode(Mode::kFree), CommandStatus::kAccepted);
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 1.0, 0.5));
  run(1000);  // FREE, pushed
  backend.set_external_wrist_force(Eigen::Vector3d::Zero());
  ASSERT_EQ(supervisor.request_mode(Mode::kLocked), CommandStatus::kAccepted);
  run(2500);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_NE(supervisor.mode(), Mode::kFault);
  EXPECT_EQ(backend.environment_failures(), 0u);
}

}  // namespace
}  // namespace freewrist
