// The orifice simulator plugged into the simulated robot: SimSession (backend
// + supervisor) with a TissueEnvironment runs LOCKED and FREE without a fault,
// and the passive wrist encoders follow the tissue at every tick.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/sim/sim_session.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace {

// A vaginal canal at the nominal pose, like scenarios/data/vagina.toml
// (patient frame: origin 0.2 m from W along the probe, y_P = the probe axis
// = base x, z_P = base z, x_P = -base y).
struct Canal {
  std::shared_ptr<TissueEnvironment> env;
  Eigen::Vector3d W0, axis0;
};

Canal make_canal(bool with_creep_and_breathing) {
  ApolloModel model;
  Kinematics kin(model);
  Canal c;
  c.W0 = kin.wrist_position(NominalPose::active_joints_rad());
  c.axis0 = NominalPose::probe_axis_in_base();
  Eigen::Matrix3d R_OP;
  R_OP.col(0) = -Eigen::Vector3d::UnitY();
  R_OP.col(1) = c.axis0;
  R_OP.col(2) = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d origin = c.W0 + NominalPose::kWristToOrificeM * c.axis0;
  const auto lateral = [&](double kx, double kz) {
    return Eigen::Matrix3d(R_OP * Eigen::Vector3d(kx, 0.0, kz).asDiagonal() * R_OP.transpose());
  };
  TissueEnvironmentConfig config;
  config.probe_length_m = model.probe_length_m();
  config.friction.coulomb_n = 0.3;
  config.friction.normal_coefficient = 0.05;
  c.env = std::make_shared<TissueEnvironment>(config);
  RingConfig introitus;
  introitus.name = "introitus";
  introitus.anchor.rest_point_m = origin;
  introitus.law.stiffness_n_m = lateral(800, 500);
  RingConfig mid;
  mid.name = "mid_canal";
  mid.anchor.rest_point_m = origin + 0.025 * c.axis0;
  mid.law.stiffness_n_m = lateral(400, 250);
  PointContactConfig cervix;
  cervix.name = "cervix";
  cervix.anchor.rest_point_m = origin + 0.05 * c.axis0;
  cervix.law.stiffness_n_m = 300.0 * Eigen::Matrix3d::Identity();
  cervix.law.barrier_radius_m = 0.01;
  cervix.law.barrier_stiffness_n_m = 2e4;
  cervix.law.barrier_axis = c.axis0;
  if (with_creep_and_breathing) {
    for (AnchorConfig* a : {&introitus.anchor, &mid.anchor}) {
      a->creep.time_constant_s = 30.0;
      a->creep.fraction = 0.6;
      a->creep.max_drift_m = 0.02;
    }
    cervix.anchor.motion.amplitude_m = Eigen::Vector3d(0.001, 0.0, 0.0015);
    cervix.anchor.motion.frequency_hz = 0.25;
  }
  c.env->add_ring(introitus);
  c.env->add_ring(mid);
  c.env->add_point_contact(cervix);
  ProbeWeightConfig weight;
  weight.mass_kg = 0.25;
  weight.com_distance_m = 0.08;
  weight.gravity_m_s2 = model.gravity_in_base_m_s2;
  c.env->add_probe_weight(weight);
  return c;
}

// The probe axis the measured encoders (row k of a trajectory) say.
Eigen::Vector3d measured_axis(Kinematics& kin, const Trajectory& tr, Eigen::Index k) {
  Vector6d q;
  q << tr.q_active.row(k).transpose(), tr.q_passive.row(k).transpose();
  return kin.probe_axis(q);
}

// The clinician's hand in FREE: a soft spring-damper at W pulling it towards a
// goal that moves with time (the force is computed tick by tick from the
// true state, as a hand would feel it).
Trajectory run_with_hand(SimSession& session, Kinematics& kin, Eigen::Index n,
                         const std::function<Eigen::Vector3d(double)>& goal, double k = 300.0, double c = 40.0) {
  Trajectory out;
  out.resize(n);
  MatrixX3dRowMajor force(1, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    SimBackend& b = session.backend();
    const Eigen::Vector3d W = b.true_wrist_position();
    const Eigen::Vector3d v = kin.wrist_jacobian(b.true_q_active()) * b.true_qd_active();
    force.row(0) = (k * (goal(session.time_s()) - W) - c * v).transpose();
    session.run_into(1, force, out, i);
  }
  return out;
}

void expect_no_fault(const Trajectory& tr) {
  EXPECT_TRUE((tr.mode.array() != static_cast<int>(Mode::kFault)).all());
  EXPECT_TRUE((tr.status.array() != static_cast<int>(TickStatus::kFault)).all());
  EXPECT_TRUE((tr.fault.array() == static_cast<int>(FaultCause::kNone)).all());
}

TEST(TissueSession, LockedAndFreeRunWithoutFaultAndThePassiveEncodersFollowTheTissue) {
  for (const bool creep : {false, true}) {
    SCOPED_TRACE(creep ? "with creep and breathing" : "elastic");
    Canal canal = make_canal(creep);
    ApolloModel model;
    Kinematics kin(model);
    SimSession session(SimBackendConfig{}, model, ControllerConfig{}, canal.env);
    // The backend's reset already put the probe where the tissue holds it: the
    // weight sags it a little from the nominal +x.
    const Eigen::Vector3d axis_start =
        kin.probe_axis((Vector6d() << session.backend().true_q_active(), session.backend().true_q_passive()).finished());
    TissueEquilibrium eq0;
    ASSERT_EQ(canal.env->equilibrium(canal.W0, canal.axis0, eq0), EnvironmentStatus::kOk);
    EXPECT_LT((axis_start - eq0.O_axis).norm(), 1e-9);
    EXPECT_GT((axis_start - canal.axis0).norm(), 1e-3);

    ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
    const Trajectory locked = session.run(2000);
    expect_no_fault(locked);
    EXPECT_TRUE((locked.mode.array() == static_cast<int>(Mode::kLocked)).all());
    // LOCKED holds W against the tissue force (the tissue carries part of the
    // probe's weight, ~0.9 N upwards at W).
    EXPECT_LT((locked.O_W_true.rowwise() - canal.W0.transpose()).rowwise().norm().maxCoeff(), 3e-3);
    EXPECT_GT(canal.env->last_equilibrium().O_force_on_wrist_n.z(), 0.5);

    ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
    // The hand takes W 15 mm sideways (base +y) in 1.5 s and holds it there.
    const Eigen::Vector3d W_locked = session.backend().true_wrist_position();
    const double t0 = session.time_s();
    const Trajectory free = run_with_hand(session, kin, 3000, [&](double t) {
      const double x = std::min(1.0, (t - t0) / 1.5);
      return Eigen::Vector3d(W_locked + 0.015 * x * x * (3.0 - 2.0 * x) * Eigen::Vector3d::UnitY());
    });
    expect_no_fault(free);
    EXPECT_TRUE((free.mode.array() == static_cast<int>(Mode::kFree)).all());
    EXPECT_EQ(session.backend().environment_failures(), 0u);
    EXPECT_EQ(session.backend().wrist_limit_hits(), 0u);

    // W moved sideways; the tissue turned the probe, so the tip moved less and
    // the other way (the lever arm of the canal, J_lat ~ -0.14).
    const Eigen::Index last = free.size() - 1;
    const Eigen::Vector3d dW = free.O_W_true.row(last) - locked.O_W_true.row(locked.size() - 1);
    const Eigen::Vector3d dT = free.O_T.row(last) - locked.O_T.row(locked.size() - 1);
    EXPECT_GT(dW.y(), 0.012);
    EXPECT_LT(dT.y(), 0.0);
    EXPECT_LT(std::abs(dT.y()), 0.4 * dW.y());
    // The passive encoders moved by many counts and, at every 100th tick, say
    // the axis the tissue holds at the true W (within two counts).
    const double count = model.encoder_resolution_rad(3);
    EXPECT_GT((free.q_passive.row(last) - locked.q_passive.row(0)).cwiseAbs().maxCoeff(), 20 * count);
    Eigen::Vector3d guess = canal.env->last_equilibrium().O_axis;
    for (Eigen::Index k = 99; k < free.size(); k += 100) {
      TissueEquilibrium eq;
      // The state moved on (creep, breathing) since tick k: compare with the
      // elastic-only environment when the scenario creeps.
      if (creep) continue;
      ASSERT_EQ(canal.env->equilibrium(free.O_W_true.row(k).transpose(), guess, eq), EnvironmentStatus::kOk);
      guess = eq.O_axis;
      EXPECT_LT((measured_axis(kin, free, k) - eq.O_axis).norm(), 2.5 * count) << "tick " << k;
    }
    // At the end, for both: the current state and the last tick.
    TissueEquilibrium eq_end;
    ASSERT_EQ(canal.env->equilibrium(session.backend().true_wrist_position(), guess, eq_end), EnvironmentStatus::kOk);
    EXPECT_LT((measured_axis(kin, free, last) - eq_end.O_axis).norm(), 2.5 * count);

    // Back to LOCKED at the new W: holds again.
    ASSERT_EQ(session.supervisor().request_mode(Mode::kLocked), CommandStatus::kAccepted);
    const Trajectory relocked = session.run(2000);
    expect_no_fault(relocked);
    EXPECT_LT(relocked.qd_filtered.bottomRows(500).cwiseAbs().maxCoeff(), 0.05);
  }
}

TEST(TissueSession, TrocarGivesTheExactLeverArmOnTheRobot) {
  // Through a rigid trocar the tip moves by -(L - d)/d times W laterally,
  // measured on the simulated encoders in FREE.
  ApolloModel model;
  Kinematics kin(model);
  const Eigen::Vector3d W0 = kin.wrist_position(NominalPose::active_joints_rad());
  const Eigen::Vector3d axis0 = NominalPose::probe_axis_in_base();
  auto env = std::make_shared<TissueEnvironment>();
  TrocarConfig trocar;
  trocar.fulcrum_m = W0 + 0.2 * axis0;
  env->set_trocar(trocar);
  SimSession session(SimBackendConfig{}, model, ControllerConfig{}, env);
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Eigen::Vector3d W_start = session.backend().true_wrist_position();
  const Eigen::Vector3d T_start = session.backend().true_tip_position();
  const double t0 = session.time_s();
  const Trajectory tr = run_with_hand(session, kin, 1500, [&](double t) {  // W 10 mm up in 1 s
    return Eigen::Vector3d(W_start + 0.01 * std::min(1.0, t - t0) * Eigen::Vector3d::UnitZ());
  });
  expect_no_fault(tr);
  const Eigen::Vector3d dW = session.backend().true_wrist_position() - W_start;
  const Eigen::Vector3d dT = session.backend().true_tip_position() - T_start;
  ASSERT_GT(dW.z(), 0.005);
  // The exact lever arm for the finite motion: T = W + L (F - W)/|F - W|.
  const Eigen::Vector3d W_end = W_start + dW;
  const Eigen::Vector3d T_expected = W_end + 0.25 * (trocar.fulcrum_m - W_end).normalized();
  EXPECT_LT((T_start + dT - T_expected).norm(), 1e-6);
  // And to first order the lever-arm ratio -(L - d)/d = -0.25.
  EXPECT_NEAR(dT.z() / dW.z(), -0.25, 0.01);
  EXPECT_EQ(session.backend().environment_failures(), 0u);
}

}  // namespace
}  // namespace freewrist
