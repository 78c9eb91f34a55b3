// The orifice simulator (docs/tissue.md): element derivatives against finite
// differences, the equilibrium (zero moment about W, f_W = -dE*/dW), the
// interaction matrix J of each model against the lever-arm formula and the
// table of docs/tissue.md, creep moving the instantaneous centre of rotation,
// breathing, friction, solver statuses and configuration errors.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <string>

#include <Eigen/Geometry>

#include "expect_config_error.hpp"
#include "freewrist/model/apollo_model.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

constexpr double kL = 0.25;  // probe length

// The check frame of docs/tissue.md: W at the origin, the probe along +y (the
// insertion frame: y along the probe, x and z lateral).
const Eigen::Vector3d kAxisY = Eigen::Vector3d::UnitY();

/// Lateral stiffness in the (x, z) plane: k1 along (cos a, 0, sin a), k2 along
/// (-sin a, 0, cos a) (the angle from x towards z), nothing along y.
Eigen::Matrix3d lateral(double k1, double k2, double angle_deg = 0.0) {
  const double a = angle_deg * kPi / 180.0;
  const Eigen::Vector3d e1(std::cos(a), 0.0, std::sin(a));
  const Eigen::Vector3d e2(-std::sin(a), 0.0, std::cos(a));
  return k1 * e1 * e1.transpose() + k2 * e2 * e2.transpose();
}

RingConfig ring(const std::string& name, double depth, const Eigen::Matrix3d& K) {
  RingConfig c;
  c.name = name;
  c.anchor.rest_point_m = depth * kAxisY;
  c.law.stiffness_n_m = K;
  return c;
}

PointContactConfig cervix(double k, double barrier_radius = 0.0, double barrier_k = 0.0) {
  PointContactConfig c;
  c.name = "cervix";
  c.anchor.rest_point_m = kL * kAxisY;
  c.law.stiffness_n_m = k * Eigen::Matrix3d::Identity();
  c.law.barrier_radius_m = barrier_radius;
  c.law.barrier_stiffness_n_m = barrier_k;
  c.law.barrier_axis = kAxisY;
  return c;
}

std::shared_ptr<TissueEnvironment> make_env() {
  TissueEnvironmentConfig config;
  config.probe_length_m = kL;
  return std::make_shared<TissueEnvironment>(config);
}

// The three rows of the the table of docs/tissue.md.
std::shared_ptr<TissueEnvironment> design_row1() {
  auto env = make_env();
  env->add_ring(ring("ring", 0.20, lateral(500, 500)));
  return env;
}
std::shared_ptr<TissueEnvironment> design_row2() {
  auto env = make_env();
  env->add_ring(ring("outer", 0.17, lateral(500, 500)));
  env->add_ring(ring("inner", 0.22, lateral(1000, 1000)));
  return env;
}
// docs/tissue.md does not list the parameters of row 3; these round values (two
// anisotropic rings with principal axes turned by +20 and -15 deg, and an
// isotropic 300 N/m cervix spring at the tip) reproduce it to 2e-3.
std::shared_ptr<TissueEnvironment> design_row3() {
  auto env = make_env();
  env->add_ring(ring("outer", 0.17, lateral(1000, 200, 20.0)));
  env->add_ring(ring("inner", 0.22, lateral(2000, 1200, -15.0)));
  env->add_point_contact(cervix(300.0));
  return env;
}

// Every model of the simulator, in the check frame, with a name.
struct NamedModel {
  std::string name;
  std::function<std::shared_ptr<TissueEnvironment>()> make;
};

std::vector<NamedModel> all_models() {
  std::vector<NamedModel> models;
  models.push_back({"single_ring", design_row1});
  models.push_back({"two_rings", design_row2});
  models.push_back({"anisotropic_canal_and_cervix", design_row3});
  models.push_back({"foam_stiffening", [] {
                      auto env = make_env();
                      RingConfig front = ring("front", 0.18, lateral(400, 400));
                      front.law.stiffening_length_m = 0.008;
                      RingConfig back = ring("back", 0.22, lateral(400, 400));
                      back.law.stiffening_length_m = 0.008;
                      env->add_ring(front);
                      env->add_ring(back);
                      return env;
                    }});
  models.push_back({"cervix_barrier_engaged", [] {
                      auto env = make_env();
                      env->add_ring(ring("introitus", 0.20, lateral(800, 400, 10.0)));
                      env->add_point_contact(cervix(300.0, 0.002, 2e4));  // 2 mm: engaged by the test poses
                      return env;
                    }});
  models.push_back({"ring_in_its_end_fade", [] {
                      // A ring 3 mm before the tip: the test poses put its contact
                      // inside the fade (and one of them beyond the tip).
                      auto env = make_env();
                      env->add_ring(ring("introitus", 0.20, lateral(800, 400, 10.0)));
                      env->add_ring(ring("deep", 0.247, lateral(900, 300, -25.0)));
                      env->add_point_contact(cervix(300.0));
                      return env;
                    }});
  models.push_back({"ring_with_probe_weight", [] {
                      auto env = make_env();
                      env->add_ring(ring("ring", 0.20, lateral(500, 500)));
                      ProbeWeightConfig w;
                      w.mass_kg = 0.25;
                      w.com_distance_m = 0.08;
                      env->add_probe_weight(w);
                      return env;
                    }});
  models.push_back({"ring_with_axial_stiffness_and_creep_state", [] {
                      auto env = make_env();
                      RingConfig a = ring("a", 0.19, Eigen::Vector3d(700, 300, 500).asDiagonal());
                      a.anchor.creep.time_constant_s = 20.0;
                      a.anchor.creep.fraction = 0.5;
                      RingConfig b = ring("b", 0.23, lateral(600, 900, 30.0));
                      b.anchor.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.002);
                      b.anchor.motion.frequency_hz = 0.25;
                      env->add_ring(a);
                      env->add_ring(b);
                      // Give the state some history: creep and a breathing phase.
                      EnvironmentSample s;
                      Eigen::Vector3d axis = kAxisY;
                      for (int k = 0; k <= 300; ++k) {
                        const double t = 0.1 * k;
                        env->evaluate(t, Eigen::Vector3d(0.01 * std::min(1.0, t / 5.0), 0.0, 0.004), axis, s);
                        axis = s.O_probe_axis;
                      }
                      return env;
                    }});
  return models;
}

// Poses where the tissue is loaded: W off the rest configuration.
std::vector<Eigen::Vector3d> test_wrists() {
  return {Eigen::Vector3d(0.004, -0.003, 0.0), Eigen::Vector3d(-0.012, 0.006, 0.007),
          Eigen::Vector3d(0.015, 0.0, -0.011)};
}

// ------------------------------------------------------------------ spring laws and element derivatives

TEST(TissueSpringLaw, GradientAndHessianMatchFiniteDifferences) {
  std::vector<SpringLawConfig> laws(3);
  laws[0].stiffness_n_m = lateral(800, 300, 25.0);
  laws[1].stiffness_n_m = lateral(800, 300, 25.0) + 100.0 * kAxisY * kAxisY.transpose();
  laws[1].stiffening_length_m = 0.005;
  laws[2].stiffness_n_m = 300.0 * Eigen::Matrix3d::Identity();
  laws[2].barrier_radius_m = 0.004;
  laws[2].barrier_stiffness_n_m = 2e4;
  laws[2].barrier_axis = kAxisY;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 0.006);
  for (std::size_t i = 0; i < laws.size(); ++i) {
    const SpringLaw law(laws[i], "law");
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d d(n(rng), n(rng), n(rng));
      double E;
      Eigen::Vector3d g;
      Eigen::Matrix3d H;
      law.evaluate(d, E, g, H);
      const double h = 1e-7;
      for (int j = 0; j < 3; ++j) {
        double Ep, Em;
        Eigen::Vector3d gp, gm;
        Eigen::Matrix3d Hp, Hm;
        law.evaluate(d + h * Eigen::Vector3d::Unit(j), Ep, gp, Hp);
        law.evaluate(d - h * Eigen::Vector3d::Unit(j), Em, gm, Hm);
        EXPECT_NEAR((Ep - Em) / (2 * h), g(j), 1e-6 * (1.0 + g.norm())) << "law " << i;
        EXPECT_TRUE(((gp - gm) / (2 * h)).isApprox(H.col(j), 1e-5)) << "law " << i << "\n" << H;
      }
    }
  }
  // The stiffening law doubles the stiffness along the stiffest direction at the stiffening length.
  SpringLawConfig foam;
  foam.stiffness_n_m = lateral(400, 400);
  foam.stiffening_length_m = 0.008;
  double E;
  Eigen::Vector3d g;
  Eigen::Matrix3d H;
  SpringLaw(foam, "foam").evaluate(Eigen::Vector3d(0.008, 0, 0), E, g, H);
  EXPECT_NEAR(g.x() / 0.008, 800.0, 1e-9);
}

TEST(TissueRing, ContactWindowIsSmoothAndFadesOnlyNearTheEnds) {
  double w, dw, d2w;
  RingElement::window(0.2, kL, 0.005, w, dw, d2w);
  EXPECT_EQ(w, 1.0);
  EXPECT_EQ(dw, 0.0);
  RingElement::window(0.26, kL, 0.005, w, dw, d2w);
  EXPECT_EQ(w, 0.0);
  RingElement::window(0.0025, kL, 0.005, w, dw, d2w);
  EXPECT_NEAR(w, 0.5, 1e-15);
  for (const double s : {0.001, 0.0031, 0.2461, 0.2488}) {
    const double h = 1e-8;
    double wp, dwp, d2wp, wm, dwm, d2wm;
    RingElement::window(s, kL, 0.005, w, dw, d2w);
    RingElement::window(s + h, kL, 0.005, wp, dwp, d2wp);
    RingElement::window(s - h, kL, 0.005, wm, dwm, d2wm);
    EXPECT_NEAR((wp - wm) / (2 * h), dw, 1e-5 * (1 + std::abs(dw)));
    EXPECT_NEAR((dwp - dwm) / (2 * h), d2w, 1e-4 * (1 + std::abs(d2w)));
  }
  RingConfig bad = ring("wall", 0.2, lateral(5, 5));
  bad.end_fade_m = 0.0;
  EXPECT_THROW(RingElement{bad}, ConfigError);
}

double energy_at(TissueEnvironment& env, const Eigen::Vector3d& W, const Eigen::Vector3d& u) {
  ProbeTerms t;
  EXPECT_TRUE(env.terms(W, u, t));
  return t.energy_j;
}

TEST(TissueElements, AxisAndWristDerivativesMatchFiniteDifferences) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  for (const NamedModel& model : all_models()) {
    auto env = model.make();
    for (const Eigen::Vector3d& W : test_wrists()) {
      const Eigen::Vector3d u = (kAxisY + 0.08 * Eigen::Vector3d(n(rng), n(rng), n(rng))).normalized();
      ProbeTerms t;
      ASSERT_TRUE(env->terms(W, u, t));
      const double h = 1e-7;
      for (int j = 0; j < 3; ++j) {
        const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(j);
        // u as a free 3-vector (the elements' derivatives are Euclidean).
        EXPECT_NEAR((energy_at(*env, W, u + e) - energy_at(*env, W, u - e)) / (2 * h), t.grad_axis(j),
                    1e-6 * (1.0 + t.grad_axis.norm()))
            << model.name;
        EXPECT_NEAR((energy_at(*env, W + e, u) - energy_at(*env, W - e, u)) / (2 * h), t.grad_wrist(j),
                    1e-6 * (1.0 + t.grad_wrist.norm()))
            << model.name;
        ProbeTerms tp, tm;
        ASSERT_TRUE(env->terms(W, u + e, tp));
        ASSERT_TRUE(env->terms(W, u - e, tm));
        EXPECT_LT(((tp.grad_axis - tm.grad_axis) / (2 * h) - t.hess_axis.col(j)).norm(),
                  1e-5 * (1.0 + t.hess_axis.norm()))
            << model.name;
      }
    }
  }
}

// ------------------------------------------------------------------ the equilibrium

TEST(TissueEquilibrium, EveryModelHasZeroMomentAboutWAndForceIsMinusGradientOfEnergyMinimum) {
  for (const NamedModel& model : all_models()) {
    auto env = model.make();
    for (const Eigen::Vector3d& W : test_wrists()) {
      TissueEquilibrium eq;
      ASSERT_EQ(env->equilibrium(W, kAxisY, eq), EnvironmentStatus::kOk) << model.name;
      // The moment about W: the tangent gradient, recomputed independently.
      ProbeTerms t;
      ASSERT_TRUE(env->terms(W, eq.O_axis, t));
      const Eigen::Vector3d moment = eq.O_axis.cross(t.grad_axis);
      EXPECT_LT(moment.norm(), 1e-9) << model.name;
      EXPECT_LT(eq.tangent_gradient_nm, 1e-9) << model.name;
      EXPECT_GE(eq.min_curvature_nm_rad, 0.0) << model.name;  // a minimum, not a saddle
      EXPECT_NEAR(eq.O_axis.norm(), 1.0, 1e-14);
      // f_W = -dE*/dW, E*(W) = min_u E(u; W), by central differences.
      const double h = 1e-6;
      Eigen::Vector3d dE;
      for (int j = 0; j < 3; ++j) {
        TissueEquilibrium ep, em;
        ASSERT_EQ(env->equilibrium(W + h * Eigen::Vector3d::Unit(j), eq.O_axis, ep), EnvironmentStatus::kOk);
        ASSERT_EQ(env->equilibrium(W - h * Eigen::Vector3d::Unit(j), eq.O_axis, em), EnvironmentStatus::kOk);
        dE(j) = (ep.energy_j - em.energy_j) / (2 * h);
      }
      EXPECT_LT((eq.O_force_on_wrist_n + dE).norm(), 1e-6 * (1.0 + dE.norm()))
          << model.name << " f_W " << eq.O_force_on_wrist_n.transpose() << " -dE* " << -dE.transpose();
      EXPECT_GT(eq.energy_j, -1.0);  // sanity
    }
  }
}

TEST(TissueEquilibrium, WarmStartTakesFewIterationsColdStartConverges) {
  auto env = design_row3();
  const Eigen::Vector3d W(0.01, 0.0, -0.006);
  TissueEquilibrium cold, warm, warm_again;
  ASSERT_EQ(env->equilibrium(W, Eigen::Vector3d(0.3, 1.0, -0.4), cold), EnvironmentStatus::kOk);
  EXPECT_GT(cold.iterations, 2);
  // One millisecond of a 0.1 m/s motion later.
  ASSERT_EQ(env->equilibrium(W + Eigen::Vector3d(1e-4, 0, 0), cold.O_axis, warm), EnvironmentStatus::kOk);
  EXPECT_LE(warm.iterations, 3);
  ASSERT_EQ(env->equilibrium(W, cold.O_axis, warm_again), EnvironmentStatus::kOk);
  EXPECT_LE(warm_again.iterations, 1);
  EXPECT_LT((warm_again.O_axis - cold.O_axis).norm(), 1e-12);
}

TEST(TissueEquilibrium, NotConvergedIsAStatusNeverASilentAnswer) {
  TissueEnvironmentConfig config;
  config.solver.max_iterations = 1;
  TissueEnvironment env(config);
  env.add_ring(ring("outer", 0.17, lateral(500, 500)));
  env.add_ring(ring("inner", 0.22, lateral(1000, 1000)));
  TissueEquilibrium eq;
  EXPECT_EQ(env.equilibrium(Eigen::Vector3d(0.02, 0, 0.01), Eigen::Vector3d(1, 1, 1), eq),
            EnvironmentStatus::kNotConverged);
  EXPECT_GT(eq.tangent_gradient_nm, config.solver.tolerance_nm);
  EXPECT_TRUE(eq.O_axis.allFinite());
  EnvironmentSample s;
  EXPECT_EQ(env.evaluate(0.0, Eigen::Vector3d(0.02, 0, 0.01), Eigen::Vector3d(1, 1, 1), s),
            EnvironmentStatus::kNotConverged);
  // Invalid inputs.
  const double nan = std::nan("");
  EXPECT_EQ(env.evaluate(0.0, Eigen::Vector3d(nan, 0, 0), kAxisY, s), EnvironmentStatus::kInvalidInput);
  EXPECT_EQ(env.evaluate(0.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), s), EnvironmentStatus::kInvalidInput);
  EXPECT_EQ(env.evaluate(nan, Eigen::Vector3d::Zero(), kAxisY, s), EnvironmentStatus::kInvalidInput);
}

/// An element that works for `good` calls of add_terms, then fails (as a
/// Python element that raises).
class FailingElement final : public TissueElement {
 public:
  explicit FailingElement(int good) : good_(good) {}
  bool add_terms(const ProbePose&, ProbeTerms&) noexcept override { return calls_++ < good_; }
  const char* name() const noexcept override { return "failing"; }
  void fail_from_now() { good_ = calls_; }

 private:
  int good_, calls_ = 0;
};

TEST(TissueEquilibrium, AFailingElementHoldsTheLastGoodForceOverConsecutiveTicks) {
  auto env = make_env();  // two rings: one alone would pivot the probe to zero force
  env->add_ring(ring("outer", 0.17, lateral(500, 500)));
  env->add_ring(ring("inner", 0.22, lateral(1000, 1000)));
  auto failing = std::make_shared<FailingElement>(1 << 30);
  env->add_element(failing);
  const Eigen::Vector3d W(0.01, 0.0, 0.004);
  EnvironmentSample s;
  ASSERT_EQ(env->evaluate(0.0, W, kAxisY, s), EnvironmentStatus::kOk);
  const Eigen::Vector3d good_force = s.O_force_on_wrist_n, good_axis = s.O_probe_axis;
  ASSERT_GT(good_force.norm(), 0.1);  // a real force to hold
  failing->fail_from_now();
  for (int k = 1; k <= 3; ++k) {
    ASSERT_EQ(env->evaluate(1e-3 * k, W, good_axis, s), EnvironmentStatus::kNotConverged) << k;
    EXPECT_GE(env->last_equilibrium().failed_element, 0);
    EXPECT_EQ(s.O_force_on_wrist_n, good_force) << "tick " << k;
    EXPECT_EQ(s.O_probe_axis, good_axis);
  }
  env->reset();
  ASSERT_EQ(env->evaluate(0.0, W, kAxisY, s), EnvironmentStatus::kNotConverged);
  EXPECT_TRUE(s.O_force_on_wrist_n.isZero(0.0));  // nothing good since the reset: nothing to hold
}

TEST(TissueEquilibrium, LeavesASaddleAlongNegativeCurvature) {
  // The probe weight alone, the probe balanced straight up: a stationary
  // point with zero gradient that is a maximum. The solver must hang it down.
  auto env = make_env();
  ProbeWeightConfig w;
  w.mass_kg = 0.25;
  w.com_distance_m = 0.1;
  env->add_probe_weight(w);
  TissueEquilibrium eq;
  ASSERT_EQ(env->equilibrium(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), eq), EnvironmentStatus::kOk);
  EXPECT_LT((eq.O_axis + Eigen::Vector3d::UnitZ()).norm(), 1e-6);
  EXPECT_GT(eq.min_curvature_nm_rad, 0.0);
}

TEST(TissueEquilibrium, EmptyEnvironmentHoldsTheAxisLikeFreeSpace) {
  auto env = make_env();
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, 1.0, -0.1).normalized();
  EnvironmentSample s;
  ASSERT_EQ(env->evaluate(0.0, Eigen::Vector3d(0.1, 0.2, 0.3), axis, s), EnvironmentStatus::kOk);
  EXPECT_TRUE(s.O_probe_axis.isApprox(axis, 1e-15));
  EXPECT_TRUE(s.O_force_on_wrist_n.isZero(0.0));
}

// ------------------------------------------------------------------ J in the insertion frame

// The check frame is the insertion frame (y along the probe, x and z lateral).
Eigen::Matrix3d J_of(WristEnvironment& env, const Eigen::Vector3d& W = Eigen::Vector3d::Zero(),
                     const Eigen::Vector3d& axis = kAxisY) {
  EnvironmentStatus worst;
  const Eigen::Matrix3d J = interaction_matrix_fd(env, 0.0, W, axis, kL, 1e-5, &worst);
  EXPECT_EQ(worst, EnvironmentStatus::kOk);
  return J;
}

TEST(TissueInteractionMatrix, DesignTableRow1OneRingIsTheLeverArm) {
  auto env = design_row1();
  const Eigen::Matrix3d J = J_of(*env);
  const Eigen::Matrix3d expected = Eigen::Vector3d(-0.25, 1.0, -0.25).asDiagonal();
  EXPECT_LT((J - expected).cwiseAbs().maxCoeff(), 1e-7) << J;
}

TEST(TissueInteractionMatrix, DesignTableRow2TwoRingsMoveThePivot) {
  auto env = design_row2();
  const Eigen::Matrix3d J = J_of(*env);
  // Linear analysis: J_lat = 1 - L (sum k s) / (sum k s^2) = -0.21321.
  const double expected = 1.0 - kL * (500 * 0.17 + 1000 * 0.22) / (500 * 0.17 * 0.17 + 1000 * 0.22 * 0.22);
  EXPECT_NEAR(expected, -0.213, 5e-4);
  EXPECT_NEAR(J(0, 0), expected, 1e-6);
  EXPECT_NEAR(J(2, 2), expected, 1e-6);
  EXPECT_NEAR(J(1, 1), 1.0, 1e-7);
  EXPECT_LT(std::abs(J(0, 2)) + std::abs(J(2, 0)) + J.row(1).cwiseAbs().sum() - 1.0, 1e-6) << J;
}

TEST(TissueInteractionMatrix, DesignTableRow3AnisotropicCanalAndCervixIsCoupled) {
  auto env = design_row3();
  const Eigen::Matrix3d J = J_of(*env);
  Eigen::Matrix3d design;
  design << -0.18, 0.0, -0.017, 0.0, 1.0, 0.0, -0.03, 0.0, -0.141;
  EXPECT_LT((J - design).cwiseAbs().maxCoeff(), 5e-3) << J;
  EXPECT_GT(std::abs(J(0, 0) - J(2, 2)), 0.02);  // Jxx != Jzz
  EXPECT_GT(std::abs(J(0, 2)), 5e-3);            // coupled
  EXPECT_GT(std::abs(J(2, 0)), 5e-3);
  EXPECT_NEAR(J(1, 1), 1.0, 1e-6);  // the y row stays (0, 1, 0) near the axis
  EXPECT_LT(std::abs(J(1, 0)) + std::abs(J(1, 2)), 1e-6);
}

TEST(TissueInteractionMatrix, SingleRingIsAnExactFixedRcmEvenOffAxis) {
  // The trap of docs/tissue.md: one elastic ring on its own is a trocar.
  auto env = design_row1();
  const Eigen::Vector3d W(0.03, -0.02, 0.01);
  TissueEquilibrium eq;
  ASSERT_EQ(env->equilibrium(W, kAxisY, eq), EnvironmentStatus::kOk);
  EXPECT_LT(eq.energy_j, 1e-20);
  EXPECT_LT(eq.O_force_on_wrist_n.norm(), 1e-9);
  const Eigen::Vector3d A = 0.2 * kAxisY;
  EXPECT_LT((eq.O_axis - (A - W).normalized()).norm(), 1e-10);
}

TEST(TissueInteractionMatrix, TrocarIsTheLeverArmWithZeroLateralForce) {
  for (const double d : {0.08, 0.15, 0.2}) {
    auto env = make_env();
    TrocarConfig trocar;
    trocar.fulcrum_m = d * kAxisY;
    env->set_trocar(trocar);
    ShaftFrictionConfig friction;
    friction.coulomb_n = 1.0;
    env->set_friction(friction);
    const Eigen::Matrix3d J = J_of(*env);
    const double lever = -(kL - d) / d;
    const Eigen::Matrix3d expected = Eigen::Vector3d(lever, 1.0, lever).asDiagonal();
    EXPECT_LT((J - expected).cwiseAbs().maxCoeff(), 1e-7) << "d = " << d << "\n" << J;
    // Off the axis too: J in the probe frame is the lever arm for any W.
    const Eigen::Vector3d W(0.02, -0.01, 0.015);
    TissueEquilibrium eq;
    ASSERT_EQ(env->equilibrium(W, kAxisY, eq), EnvironmentStatus::kOk);
    EXPECT_LT((eq.O_axis - (d * kAxisY - W).normalized()).norm(), 1e-15);
    // No moment at W, no other contact: the trocar pushes nothing laterally.
    EXPECT_LT(eq.O_trocar_force_on_probe_n.norm(), 1e-15);
    // Moving W: the only force is the axial friction, bounded by its Coulomb level.
    EnvironmentSample s;
    Eigen::Vector3d axis = kAxisY;
    for (int k = 0; k <= 100; ++k) {
      const Eigen::Vector3d Wk = W + 1e-4 * k * Eigen::Vector3d(0.3, 1.0, -0.2);
      ASSERT_EQ(env->evaluate(1e-3 * k, Wk, axis, s), EnvironmentStatus::kOk);
      axis = s.O_probe_axis;
      EXPECT_LT((s.O_force_on_wrist_n - s.O_probe_axis * s.O_probe_axis.dot(s.O_force_on_wrist_n)).norm(), 1e-12);
      EXPECT_LE(s.O_force_on_wrist_n.norm(), 1.0 + 1e-12);
    }
    EXPECT_NEAR(s.O_force_on_wrist_n.norm(), 1.0, 1e-9);  // sliding in: saturated
    EXPECT_LT(s.O_force_on_wrist_n.dot(s.O_probe_axis), 0.0);  // opposes the insertion
  }
}

TEST(TissueInteractionMatrix, TrocarCarriesPartOfTheWeight) {
  // With the probe's weight the fulcrum's reaction balances its moment about
  // W: lateral force m g s_c / d upwards, taken off the robot.
  auto env = make_env();
  const double d = 0.2, m = 0.25, s_c = 0.08;
  TrocarConfig trocar;
  trocar.fulcrum_m = d * Eigen::Vector3d::UnitX();
  env->set_trocar(trocar);
  ProbeWeightConfig w;
  w.mass_kg = m;
  w.com_distance_m = s_c;
  env->add_probe_weight(w);
  TissueEquilibrium eq;
  ASSERT_EQ(env->equilibrium(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), eq), EnvironmentStatus::kOk);
  const Eigen::Vector3d expected(0.0, 0.0, m * 9.81 * s_c / d);
  EXPECT_LT((eq.O_trocar_force_on_probe_n - expected).norm(), 1e-12);
  EXPECT_LT((eq.O_force_on_wrist_n - expected).norm(), 1e-12);
  // The trocar outside the probe's reach is not a valid pose.
  EXPECT_EQ(env->equilibrium(Eigen::Vector3d(-0.1, 0, 0), Eigen::Vector3d::UnitX(), eq),
            EnvironmentStatus::kInvalidInput);
}

TEST(TissueInteractionMatrix, FreeSpaceIsTheIdentity) {
  FreeSpaceEnvironment free_space(kAxisY);
  EXPECT_LT((J_of(free_space) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-9);
  auto empty = make_env();
  EXPECT_LT((J_of(*empty, Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d(0.1, 1, 0)) - Eigen::Matrix3d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
}

TEST(TissueInteractionMatrix, FoamStiffeningChangesJWithDeflection) {
  // Linear rings: J hardly depends on how far W is moved. Stiffening rings
  // (foam): the pivot moves towards the stiffer, more deflected face.
  auto env = make_env();
  RingConfig front = ring("front", 0.16, lateral(400, 400));
  front.law.stiffening_length_m = 0.004;
  RingConfig back = ring("back", 0.22, lateral(400, 400));
  back.law.stiffening_length_m = 0.004;
  env->add_ring(front);
  env->add_ring(back);
  const Eigen::Matrix3d J0 = J_of(*env);
  TissueEquilibrium eq;
  const Eigen::Vector3d W(0.03, 0.0, 0.0);
  ASSERT_EQ(env->equilibrium(W, kAxisY, eq), EnvironmentStatus::kOk);
  const Eigen::Matrix3d J1 = J_of(*env, W, eq.O_axis);
  EXPECT_GT(std::abs(J1(0, 0) - J0(0, 0)), 0.01) << J0 << "\n" << J1;
}

// ------------------------------------------------------------------ creep and breathing

// The instantaneous centre of rotation: the point of the probe axis whose
// lateral velocity is the least (Frobenius least squares over lateral
// motions of W): v_P(s) = (I + (s/L)(J_lat - I)) v_W.
Eigen::Vector3d icr(const Eigen::Matrix3d& J_insertion, const Eigen::Vector3d& W, const Eigen::Vector3d& u) {
  Eigen::Matrix2d M;
  M << J_insertion(0, 0) - 1.0, J_insertion(0, 2), J_insertion(2, 0), J_insertion(2, 2) - 1.0;
  const double x = -M.trace() / M.squaredNorm();
  return W + (kL * x) * u;
}

// A vaginal canal (introitus and mid-canal rings, the cervix at the tip) whose
// walls creep and whose cervix does not. If every element relaxed alike, the
// forces would all shrink by the same factor and the equilibrium would not
// move at a fixed W: creep that differs between contacts moves the ICR.
std::shared_ptr<TissueEnvironment> creeping_canal(bool creep) {
  auto env = make_env();
  RingConfig introitus = ring("introitus", 0.20, lateral(800, 500, 10.0));
  RingConfig mid = ring("mid_canal", 0.225, lateral(400, 250, 10.0));
  for (RingConfig* c : {&introitus, &mid}) {
    if (creep) {
      c->anchor.creep.time_constant_s = 20.0;
      c->anchor.creep.fraction = 0.7;
      c->anchor.creep.max_drift_m = 0.02;
    }
    env->add_ring(*c);
  }
  env->add_point_contact(cervix(300.0));
  return env;
}

// The probe swept sideways (30 mm in 5 s) then held for 60 s; the ICR from
// the FD J at the start of the hold and at its end.
double icr_motion_during_hold(bool creep, double* rest_drift) {
  auto env = creeping_canal(creep);
  EnvironmentSample s;
  Eigen::Vector3d axis = kAxisY;
  const Eigen::Vector3d sweep(0.03, 0.0, 0.0);
  Eigen::Vector3d W;
  Eigen::Vector3d icr_start = Eigen::Vector3d::Zero();
  const double dt = 0.01;
  for (int k = 0; k <= 6500; ++k) {
    const double t = k * dt;
    W = sweep * std::min(1.0, t / 5.0);
    EXPECT_EQ(env->evaluate(t, W, axis, s), EnvironmentStatus::kOk);
    axis = s.O_probe_axis;
    if (k == 500) icr_start = icr(J_of(*env, W, axis), W, axis);
  }
  const Eigen::Vector3d icr_end = icr(J_of(*env, W, axis), W, axis);
  auto* outer = dynamic_cast<RingElement*>(env->element(0).get());
  *rest_drift = (outer->anchor().rest_point() - outer->config().anchor.rest_point_m).norm();
  return (icr_end - icr_start).norm();
}

TEST(TissueCreep, TheInstantaneousCentreOfRotationMovesUnderCreepOnly) {
  double drift_creep, drift_none;
  const double moved = icr_motion_during_hold(true, &drift_creep);
  const double still = icr_motion_during_hold(false, &drift_none);
  EXPECT_GT(moved, 0.8e-3) << "the ICR moved " << moved * 1e3 << " mm";
  EXPECT_LT(still, 1e-7);
  EXPECT_GT(drift_creep, 1.5e-3);
  EXPECT_LE(drift_creep, 0.02 + 1e-12);
  EXPECT_EQ(drift_none, 0.0);
}

TEST(TissueCreep, RelaxesExponentiallyTowardsTheFractionOfTheDeflection) {
  // One tip contact, the axis fixed by a trocar so that the contact point
  // stays put: the rest point relaxes towards A0 + rho (P - A0) exactly.
  auto env = make_env();
  PointContactConfig c = cervix(100.0);
  c.anchor.creep.time_constant_s = 10.0;
  c.anchor.creep.fraction = 0.5;
  auto tip = env->add_point_contact(c);
  TrocarConfig trocar;
  trocar.fulcrum_m = 0.1 * kAxisY;
  env->set_trocar(trocar);  // the axis is fixed by W: the tip is where we put it
  const Eigen::Vector3d W(-0.004, 0.0, 0.0);  // tip at +0.006 in x (lever 1.5)
  EnvironmentSample s;
  Eigen::Vector3d axis = kAxisY;
  for (int k = 0; k <= 1000; ++k) {
    ASSERT_EQ(env->evaluate(k * 0.01, W, axis, s), EnvironmentStatus::kOk);
    axis = s.O_probe_axis;
  }
  const Eigen::Vector3d A0 = c.anchor.rest_point_m;
  const Eigen::Vector3d P = tip->contact_point();
  const Eigen::Vector3d expected = A0 + 0.5 * (1.0 - std::exp(-10.0 / 10.0)) * (P - A0);
  EXPECT_LT((tip->anchor().rest_point() - expected).norm(), 1e-6 * (P - A0).norm());
  env->reset();
  EXPECT_TRUE(tip->anchor().rest_point().isApprox(A0, 0.0));
}

TEST(TissueBreathing, RestPointsMoveAndTheProbeFollows) {
  auto env = make_env();
  RingConfig r = ring("introitus", 0.18, lateral(500, 500));
  r.anchor.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.001);
  r.anchor.motion.frequency_hz = 0.25;
  auto introitus = env->add_ring(r);
  PointContactConfig c = cervix(300.0);
  c.anchor.motion.amplitude_m = Eigen::Vector3d(0.0, 0.0, 0.003);
  c.anchor.motion.frequency_hz = 0.25;
  env->add_point_contact(c);
  EnvironmentSample s;
  Eigen::Vector3d axis = kAxisY;
  double z_min = 1.0, z_max = -1.0;
  for (int k = 0; k <= 8000; ++k) {  // two breathing periods
    const double t = k * 1e-3;
    ASSERT_EQ(env->evaluate(t, Eigen::Vector3d::Zero(), axis, s), EnvironmentStatus::kOk);
    axis = s.O_probe_axis;
    const double tip_z = kL * axis.z();
    z_min = std::min(z_min, tip_z);
    z_max = std::max(z_max, tip_z);
    if (k == 1000) {  // a quarter period: the peak
      EXPECT_NEAR(introitus->anchor().rest_point().z(), 0.001, 1e-12);
    }
  }
  // The tip follows the moving cervix and introitus: millimetres peak to peak.
  EXPECT_GT(z_max - z_min, 2e-3);
  EXPECT_LT(z_max - z_min, 6e-3);
  EXPECT_NEAR(z_max, -z_min, 1e-5);
}

// ------------------------------------------------------------------ friction

TEST(TissueFriction, CoulombAlongTheShaftWithHysteresisAndNormalForceScaling) {
  auto env = make_env();
  env->add_ring(ring("ring", 0.2, lateral(500, 500)));
  env->add_point_contact(cervix(300.0));
  ShaftFrictionConfig f;
  f.coulomb_n = 0.5;
  f.normal_coefficient = 0.2;
  f.stick_stiffness_n_m = 1e4;
  env->set_friction(f);
  EnvironmentSample s;
  Eigen::Vector3d axis = kAxisY;
  const Eigen::Vector3d lateral_offset(0.01, 0.0, 0.0);
  double axial_in = 0.0, axial_out = 0.0;
  // In by 5 mm, then out by 5 mm.
  for (int k = 0; k <= 200; ++k) {
    const double y = k <= 100 ? 5e-5 * k : 5e-5 * (200 - k);
    ASSERT_EQ(env->evaluate(1e-3 * k, lateral_offset + y * kAxisY, axis, s), EnvironmentStatus::kOk);
    axis = s.O_probe_axis;
    const double axial = (s.O_force_on_wrist_n - env->last_equilibrium().O_force_on_wrist_n).dot(axis);
    const double limit = 0.5 + 0.2 * env->last_equilibrium().normal_force_n;
    EXPECT_LE(std::abs(axial), limit + 1e-12);
    if (k == 100) axial_in = axial;
    if (k == 200) axial_out = axial;
    // Friction is along the probe: the lateral part of f_W is the tissue's alone.
    EXPECT_LT((env->friction_force() - axis * axis.dot(env->friction_force())).norm(), 1e-15);
  }
  EXPECT_LT(axial_in, -0.5);  // going in: pushed back, more than the constant part
  EXPECT_GT(axial_out, 0.5);  // going out: held back
}

// ------------------------------------------------------------------ configuration errors

TEST(TissueConfig, BadValuesAreRejectedNamingTheField) {
  auto env = make_env();
  expect_config_error([&] { env->add_ring(ring("wall", 0.2, lateral(-5, 500))); }, "ring 'wall'.law.stiffness_n_m",
                      "positive semi-definite");
  Eigen::Matrix3d asym = lateral(500, 500);
  asym(0, 2) = 50;
  expect_config_error([&] { env->add_ring(ring("wall", 0.2, asym)); }, "stiffness_n_m", "symmetric");
  expect_config_error(
      [&] {
        RingConfig c = ring("wall", 0.2, lateral(5, 5));
        c.law.stiffening_length_m = -1;
        env->add_ring(c);
      },
      "ring 'wall'.law.stiffening_length_m", ">= 0");
  expect_config_error(
      [&] {
        PointContactConfig c = cervix(300, 0.01, 0.0);
        env->add_point_contact(c);
      },
      "point contact 'cervix'.law.barrier_stiffness_n_m", "> 0 when barrier_radius_m > 0");
  expect_config_error(
      [&] {
        RingConfig c = ring("wall", 0.2, lateral(5, 5));
        c.anchor.creep.fraction = 1.5;
        env->add_ring(c);
      },
      "ring 'wall'.anchor.creep.fraction", "[0, 1]");
  expect_config_error(
      [&] {
        RingConfig c = ring("wall", 0.2, lateral(5, 5));
        c.anchor.rest_point_m.x() = std::nan("");
        env->add_ring(c);
      },
      "ring 'wall'.anchor.rest_point_m", "finite");
  expect_config_error(
      [&] {
        PointContactConfig c = cervix(300);
        c.at_tip = false;
        c.arc_length_m = 0.3;
        env->add_point_contact(c);
      },
      "point contact 'cervix'.arc_length_m", "probe length");
  expect_config_error(
      [&] {
        ProbeWeightConfig w;
        w.mass_kg = -0.1;
        env->add_probe_weight(w);
      },
      "probe weight 'probe_weight'.mass_kg", ">= 0");
  expect_config_error(
      [&] {
        ShaftFrictionConfig f;
        f.stick_stiffness_n_m = 0;
        env->set_friction(f);
      },
      "friction.stick_stiffness_n_m", "> 0");
  expect_config_error(
      [] {
        TissueEnvironmentConfig c;
        c.solver.tolerance_nm = 0;
        TissueEnvironment e(c);
      },
      "solver.tolerance_nm", ">= 1e-14");
  expect_config_error([&] { env->add_element(nullptr); }, "add_element", "null");
  EXPECT_EQ(env->element_count(), 0u);  // nothing half-added
}

}  // namespace
}  // namespace freewrist
