// Our kinematics and dynamics against Pinocchio's, in C++, in the same run.
//
// Pinocchio is a dev/bench-only comparator: the headers come from the `pin`
// wheel of the virtual environment (cmeel prefix), header-only, never a
// dependency of the library. scripts/bench.sh builds this executable when
// `pin` is installed (CMake option FREEWRIST_PINOCCHIO_PREFIX).
//
// The Pinocchio models are built from the same ApolloModel with the same
// modified-DH placements (docs/benchmarks.md): joint i sits at
// F_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Tz(d_i) Rz(offset_i) of its parent and
// turns about its z axis; link inertias are in the joint frames; the wrist
// payload is a point mass at W in body 3; the probe tip is a frame of body 6.
// Before timing anything, main() checks that every quantity agrees with
// ours to 1e-12 and refuses to run otherwise.
//
// Each pair "Ours/X" and "Pinocchio/X" computes the same output from the same
// input (one call of our API, the minimal Pinocchio algorithm for it).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

#include "freewrist/kinematics/kinematics.hpp"

namespace {

using freewrist::ApolloModel;
using freewrist::Kinematics;
using freewrist::Vector6d;

pinocchio::SE3 dh_placement(const freewrist::ModifiedDhRow& row) {
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(row.alpha_prev_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(row.theta_offset_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  // Rx(alpha) Tx(a) Tz(d) Rz(offset): translation Rx (a, 0, d), rotation Rx Rz.
  return pinocchio::SE3(Rx * Rz, Rx * Eigen::Vector3d(row.a_prev_m, 0.0, row.d_m));
}

struct PinocchioApollo {
  pinocchio::Model arm, full;
  pinocchio::FrameIndex wrist_frame = 0, tip_frame = 0;

  explicit PinocchioApollo(const ApolloModel& m) {
    arm.gravity.linear(m.gravity_in_base_m_s2);
    pinocchio::JointIndex parent = 0;
    for (int i = 0; i < freewrist::kNumActiveJoints; ++i) {
      parent = arm.addJoint(parent, pinocchio::JointModelRZ(), dh_placement(m.dh[i]), "joint" + std::to_string(i + 1));
      const freewrist::LinkInertia& link = m.links[i];
      arm.appendBodyToJoint(parent,
                            pinocchio::Inertia(link.mass_kg, link.center_of_mass_m, link.inertia_about_com_kg_m2),
                            pinocchio::SE3::Identity());
    }
    const pinocchio::SE3 to_wrist = dh_placement(m.dh[3]);
    arm.appendBodyToJoint(parent, pinocchio::Inertia(m.passive_mass_kg(), to_wrist.translation(),
                                                     Eigen::Matrix3d::Zero()),
                          pinocchio::SE3::Identity());
    wrist_frame = arm.addFrame(pinocchio::Frame("W", parent, to_wrist, pinocchio::OP_FRAME));

    parent = 0;
    for (int i = 0; i < freewrist::kNumJoints; ++i)
      parent = full.addJoint(parent, pinocchio::JointModelRZ(), dh_placement(m.dh[i]), "joint" + std::to_string(i + 1));
    tip_frame = full.addFrame(pinocchio::Frame(
        "T", parent, pinocchio::SE3(Eigen::Matrix3d::Identity(), m.probe_tip_in_frame6_m), pinocchio::OP_FRAME));
  }
};

const ApolloModel& model() {
  static const ApolloModel m;
  return m;
}
PinocchioApollo& pin_model() {
  static PinocchioApollo p(model());
  return p;
}

Eigen::Vector3d pin_wrist(const PinocchioApollo& p, pinocchio::Data& d, const Eigen::Vector3d& q) {
  pinocchio::forwardKinematics(p.arm, d, q);
  return pinocchio::updateFramePlacement(p.arm, d, p.wrist_frame).translation();
}
Eigen::Vector3d pin_tip(const PinocchioApollo& p, pinocchio::Data& d, const Vector6d& q) {
  pinocchio::forwardKinematics(p.full, d, q);
  return pinocchio::updateFramePlacement(p.full, d, p.tip_frame).translation();
}
Eigen::Matrix3d pin_jacobian(const PinocchioApollo& p, pinocchio::Data& d, const Eigen::Vector3d& q,
                             pinocchio::Data::Matrix6x& J) {
  J.setZero();
  pinocchio::computeFrameJacobian(p.arm, d, q, p.wrist_frame, pinocchio::LOCAL_WORLD_ALIGNED, J);
  return J.topRows<3>();
}

/// Largest difference between ours and Pinocchio's over random joints.
double agreement() {
  Kinematics kin(model());
  PinocchioApollo& p = pin_model();
  pinocchio::Data arm(p.arm), full(p.full);
  pinocchio::Data::Matrix6x J(6, 3);
  std::srand(7);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vector6d q = Vector6d::Random() * 3.0;
    const Eigen::Vector3d qa = q.head<3>(), qd = Eigen::Vector3d::Random();
    const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
    worst = std::max(worst, (kin.wrist_position(qa) - pin_wrist(p, arm, qa)).cwiseAbs().maxCoeff());
    worst = std::max(worst, (kin.tip_position(q) - pin_tip(p, full, q)).cwiseAbs().maxCoeff());
    worst = std::max(worst, (kin.wrist_jacobian(qa) - pin_jacobian(p, arm, qa, J)).cwiseAbs().maxCoeff());
    worst = std::max(worst, (kin.gravity_torque(qa) - pinocchio::computeGeneralizedGravity(p.arm, arm, qa))
                                .cwiseAbs().maxCoeff());
    Eigen::MatrixXd M = pinocchio::crba(p.arm, arm, qa);
    M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
    worst = std::max(worst, (kin.mass_matrix(qa) - M).cwiseAbs().maxCoeff());
    const Eigen::VectorXd bias = pinocchio::nonLinearEffects(p.arm, arm, qa, qd);
    const Eigen::VectorXd g = pinocchio::computeGeneralizedGravity(p.arm, arm, qa);
    worst = std::max(worst, (kin.coriolis_torque(qa, qd) - (bias - g)).cwiseAbs().maxCoeff());
    (void)zero;
  }
  return worst;
}

// ---------------------------------------------------------------- ours
void Ours_WristPosition(benchmark::State& state) {
  Kinematics kin(model());
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.wrist_position(q));
  }
}
void Ours_TipPosition(benchmark::State& state) {
  Kinematics kin(model());
  Vector6d q = freewrist::NominalPose::joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.tip_position(q));
  }
}
void Ours_WristJacobian(benchmark::State& state) {
  Kinematics kin(model());
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.wrist_jacobian(q));
  }
}
void Ours_GravityTorque(benchmark::State& state) {
  Kinematics kin(model());
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.gravity_torque(q));
  }
}
void Ours_MassMatrix(benchmark::State& state) {
  Kinematics kin(model());
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.mass_matrix(q));
  }
}
void Ours_CoriolisTorque(benchmark::State& state) {
  Kinematics kin(model());
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  const Eigen::Vector3d qd(0.3, -0.2, 0.1);
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(kin.coriolis_torque(q, qd));
  }
}

// ---------------------------------------------------------------- Pinocchio
void Pinocchio_WristPosition(benchmark::State& state) {
  PinocchioApollo& p = pin_model();
  pinocchio::Data d(p.arm);
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pin_wrist(p, d, q));
  }
}
void Pinocchio_TipPosition(benchmark::State& state) {
  PinocchioApollo& p = pin_model();
  pinocchio::Data d(p.full);
  Vector6d q = freewrist::NominalPose::joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pin_tip(p, d, q));
  }
}
void Pinocchio_WristJacobian(benchmark::State& state) {
  PinocchioApollo& p = pin_model();
  pinocchio::Data d(p.arm);
  pinocchio::Data::Matrix6x J(6, 3);
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pin_jacobian(p, d, q, J));
  }
}
void Pinocchio_GravityTorque(benchmark::State& state) {
  PinocchioApollo& p = pin_model();
  pinocchio::Data d(p.arm);
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pinocchio::computeGeneralizedGravity(p.arm, d, q).data());
  }
}
void Pinocchio_MassMatrix(benchmark::State& state) {
  PinocchioApollo& p = pin_model();
  pinocchio::Data d(p.arm);
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pinocchio::crba(p.arm, d, q).data());
  }
}
void Pinocchio_CoriolisTorque(benchmark::State& state) {
  // C(q, qd) qd alone: RNEA with zero acceleration and zero gravity.
  PinocchioApollo& p = pin_model();
  pinocchio::Model arm = p.arm;
  arm.gravity.setZero();
  pinocchio::Data d(arm);
  Eigen::Vector3d q = freewrist::NominalPose::active_joints_rad();
  const Eigen::Vector3d qd(0.3, -0.2, 0.1), zero = Eigen::Vector3d::Zero();
  for (auto _ : state) {
    q(0) += 1e-9;
    benchmark::DoNotOptimize(pinocchio::rnea(arm, d, q, qd, zero).data());
  }
}

BENCHMARK(Ours_WristPosition);
BENCHMARK(Pinocchio_WristPosition);
BENCHMARK(Ours_TipPosition);
BENCHMARK(Pinocchio_TipPosition);
BENCHMARK(Ours_WristJacobian);
BENCHMARK(Pinocchio_WristJacobian);
BENCHMARK(Ours_GravityTorque);
BENCHMARK(Pinocchio_GravityTorque);
BENCHMARK(Ours_MassMatrix);
BENCHMARK(Pinocchio_MassMatrix);
BENCHMARK(Ours_CoriolisTorque);
BENCHMARK(Pinocchio_CoriolisTorque);

}  // namespace

int main(int argc, char** argv) {
  const double worst = agreement();
  std::printf("agreement with Pinocchio (W, T, J_W, gravity, M, C qd; 200 random poses): max |diff| = %.3g\n", worst);
  if (!(worst <= 1e-12)) {
    std::fprintf(stderr, "error: our kinematics and Pinocchio's disagree by %.3g (> 1e-12)\n", worst);
    return 1;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
