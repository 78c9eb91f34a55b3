// Kinematics against an independent modified-DH implementation, J_W against
// finite differences, dynamics against first principles, wrist IK round trips.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "freewrist/kinematics/kinematics.hpp"

namespace freewrist {
namespace {

// ---- independent reference: plain 4x4 products of the Craig convention ----
Eigen::Matrix4d rot_x(double a) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.block<3, 3>(0, 0) = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return t;
}
Eigen::Matrix4d rot_z(double a) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.block<3, 3>(0, 0) = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}
Eigen::Matrix4d trans(double x, double y, double z) {
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  t.block<3, 1>(0, 3) << x, y, z;
  return t;
}

// Frames 0..6 of the modified-DH chain: T_{i-1,i} = Rx(alpha) Tx(a) Rz(q + off) Tz(d).
std::array<Eigen::Matrix4d, 7> reference_frames(const ApolloModel& m, const Vector6d& q) {
  std::array<Eigen::Matrix4d, 7> frames;
  frames[0] = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 6; ++i) {
    const ModifiedDhRow& r = m.dh[i];
    frames[i + 1] = frames[i] * rot_x(r.alpha_prev_rad) * trans(r.a_prev_m, 0, 0) * rot_z(q(i) + r.theta_offset_rad) *
                    trans(0, 0, r.d_m);
  }
  return frames;
}

Vector6d random_joints(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-M_PI, M_PI);
  Vector6d q;
  for (int i = 0; i < 6; ++i) q(i) = u(rng);
  return q;
}

class KinematicsTest : public ::testing::Test {
 protected:
  ApolloModel model;
  Kinematics kin{model};
  std::mt19937_64 rng{42};
};

TEST_F(KinematicsTest, WristAtZeroIsDesignValue) {
  EXPECT_TRUE(kin.wrist_position(Eigen::Vector3d::Zero()).isApprox(Eigen::Vector3d(0.25, 0.0, -0.30), 1e-15));
}

TEST_F(KinematicsTest, FramesMatchIndependentModifiedDh) {
  for (int trial = 0; trial < 200; ++trial) {
    const Vector6d q = random_joints(rng);
    const auto ref = reference_frames(model, q);
    for (int i = 1; i <= 6; ++i) {
      const Eigen::Matrix4d ours = kin.frame_in_base(q, i).matrix();
      EXPECT_LT((ours - ref[i]).cwiseAbs().maxCoeff(), 1e-14) << "frame " << i;
    }
    const Eigen::Vector3d W_ref = ref[4].block<3, 1>(0, 3);
    EXPECT_LT((kin.wrist_position(q.head<3>()) - W_ref).norm(), 1e-14);
    // W is the common origin of frames 4, 5, 6: it does not move with the wrist.
    EXPECT_LT((ref[6].block<3, 1>(0, 3) - W_ref).norm(), 1e-14);
    const Eigen::Vector4d tip_h = ref[6] * model.probe_tip_in_frame6_m.homogeneous();
    EXPECT_LT((kin.tip_position(q) - tip_h.head<3>()).norm(), 1e-14);
    EXPECT_LT((kin.probe_axis(q) - ref[6].block<3, 1>(0, 2)).norm(), 1e-13);
    EXPECT_LT((kin.frame_in_base(q, 7).translation() - tip_h.head<3>()).norm(), 1e-14);
  }
}

TEST_F(KinematicsTest, WristJacobianMatchesFiniteDifferences) {
  const double h = 1e-6;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector3d q = random_joints(rng).head<3>();
    Eigen::Matrix3d numeric;
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq(j) = h;
      numeric.col(j) = (kin.wrist_position(q + dq) - kin.wrist_position(q - dq)) / (2 * h);
    }
    EXPECT_LT((kin.wrist_jacobian(q) - numeric).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST_F(KinematicsTest, NominalPoseIsWellConditionedAndPointsAlongX) {
  const Vector6d q = NominalPose::joints_rad();
  EXPECT_LT(Kinematics::condition_number(kin.wrist_jacobian(q.head<3>())), 2.5);
  EXPECT_LT((kin.probe_axis(q) - NominalPose::probe_axis_in_base()).norm(), 1e-12);
  EXPECT_TRUE(std::isinf(Kinematics::condition_number(Eigen::Matrix3d::Zero())));
}

// Gravity torque = dV/dq with V = -sum m_i g . p_com_i, by finite differences
// of the potential computed from the reference frames.
double potential_energy(const ApolloModel& m, const Eigen::Vector3d& q_active) {
  Vector6d q = Vector6d::Zero();
  q.head<3>() = q_active;
  const auto frames = reference_frames(m, q);
  double v = 0.0;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector4d com = frames[i + 1] * m.links[i].center_of_mass_m.homogeneous();
    v -= m.links[i].mass_kg * m.gravity_in_base_m_s2.dot(com.head<3>());
  }
  v -= m.passive_mass_kg() * m.gravity_in_base_m_s2.dot(frames[4].block<3, 1>(0, 3));
  return v;
}

TEST_F(KinematicsTest, GravityTorqueIsGradientOfPotential) {
  const double h = 1e-6;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d q = random_joints(rng).head<3>();
    Eigen::Vector3d numeric;
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq(j) = h;
      numeric(j) = (potential_energy(model, q + dq) - potential_energy(model, q - dq)) / (2 * h);
    }
    EXPECT_LT((kin.gravity_torque(q) - numeric).cwiseAbs().maxCoeff(), 1e-7);
  }
}

// M(q) = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i (+ payload point mass),
// with the Jacobians of each centre of mass taken by finite differences.
Eigen::Matrix3d reference_mass_matrix(const ApolloModel& m, const Eigen::Vector3d& q_active) {
  const double h = 1e-6;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  Vector6d q = Vector6d::Zero();
  q.head<3>() = q_active;
  const auto frames = reference_frames(m, q);
  const auto com_of = [&](const Eigen::Vector3d& qa, int link) {
    Vector6d qq = Vector6d::Zero();
    qq.head<3>() = qa;
    const auto f = reference_frames(m, qq);
    if (link == 3) return Eigen::Vector3d(f[4].block<3, 1>(0, 3));
    return Eigen::Vector3d((f[link + 1] * m.links[link].center_of_mass_m.homogeneous()).head<3>());
  };
  for (int link = 0; link <= 3; ++link) {
    Eigen::Matrix3d Jv = Eigen::Matrix3d::Zero(), Jw = Eigen::Matrix3d::Zero();
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq(j) = h;
      Jv.col(j) = (com_of(q_active + dq, link) - com_of(q_active - dq, link)) / (2 * h);
      if (link < 3 && j <= link) Jw.col(j) = frames[j + 1].block<3, 1>(0, 2);  // joint j axis = z_{j+1}
    }
    const double mass = link < 3 ? m.links[link].mass_kg : m.passive_mass_kg();
    M += mass * Jv.transpose() * Jv;
    if (link < 3) {
      const Eigen::Matrix3d R = frames[link + 1].block<3, 3>(0, 0);
      M += Jw.transpose() * R * m.links[link].inertia_about_com_kg_m2 * R.transpose() * Jw;
    }
  }
  return M;
}

TEST_F(KinematicsTest, MassMatrixMatchesFirstPrinciples) {
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d q = random_joints(rng).head<3>();
    const Eigen::Matrix3d M = kin.mass_matrix(q);
    EXPECT_LT((M - reference_mass_matrix(model, q)).cwiseAbs().maxCoeff(), 1e-7);
    EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-14);
  }
}

TEST_F(KinematicsTest, CoriolisIsZeroAtRestAndQuadraticInVelocity) {
  const Eigen::Vector3d q = NominalPose::active_joints_rad();
  EXPECT_LT(kin.coriolis_torque(q, Eigen::Vector3d::Zero()).norm(), 1e-15);
  const Eigen::Vector3d qd(0.3, -0.2, 0.5);
  EXPECT_LT((kin.coriolis_torque(q, 2 * qd) - 4 * kin.coriolis_torque(q, qd)).norm(), 1e-12);
  // Power balance: qd^T (dM/dt / 2 - C) qd = 0, i.e. qd^T C(q,qd) qd = qd^T dM/dt qd / 2.
  const double h = 1e-6;
  const Eigen::Matrix3d Mdot = (kin.mass_matrix(q + h * qd) - kin.mass_matrix(q - h * qd)) / (2 * h);
  EXPECT_NEAR(qd.dot(kin.coriolis_torque(q, qd)), 0.5 * qd.dot(Mdot * qd), 1e-8);
}

TEST_F(KinematicsTest, WristAnglesRoundTripProbeAxis) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int reached = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const Vector6d q = random_joints(rng);
    const Eigen::Vector3d axis = kin.probe_axis(q);  // reachable by construction
    Eigen::Vector3d solved;
    const WristIkStatus status = kin.passive_angles_for_axis(q.head<3>(), axis, q.tail<3>(), solved);
    ASSERT_TRUE(status == WristIkStatus::kOk || status == WristIkStatus::kSingular);
    Vector6d q2;
    q2 << q.head<3>(), solved;
    EXPECT_LT((kin.probe_axis(q2) - axis).norm(), 1e-9);
    // The branch nearest the reference is the original angles themselves.
    EXPECT_LT(std::abs(std::remainder(solved(0) - q(3), 2 * M_PI)), 1e-7);
    EXPECT_LT(std::abs(std::remainder(solved(1) - q(4), 2 * M_PI)), 1e-7);
    EXPECT_DOUBLE_EQ(solved(2), q(5));
    ++reached;
  }
  EXPECT_EQ(reached, 2000);
}

TEST_F(KinematicsTest, WristReachableBandSingularBorderAndUnreachable) {
  const Eigen::Vector3d qa = NominalPose::active_joints_rad();
  const Eigen::Matrix3d R = kin.wrist_base_rotation(qa);
  const Eigen::Vector3d z4 = R.col(2), x4 = R.col(0);
  Eigen::Vector3d out;
  const Eigen::Vector3d ref = Eigen::Vector3d::Zero();
  // 90 deg from z4: the middle of the band, regular.
  EXPECT_EQ(kin.passive_angles_for_axis(qa, x4, ref, out), WristIkStatus::kOk);
  // Exactly 45 deg from z4: the border, where the branches merge.
  const Eigen::Vector3d border = (z4 + x4).normalized();
  EXPECT_EQ(kin.passive_angles_for_axis(qa, border, ref, out), WristIkStatus::kSingular);
  Vector6d q;
  q << qa, out;
  EXPECT_LT((kin.probe_axis(q) - border).norm(), 1e-7);
  // Along z4 itself: unreachable; the answer is a border axis at 45 deg.
  EXPECT_EQ(kin.passive_angles_for_axis(qa, z4, ref, out), WristIkStatus::kUnreachable);
  q << qa, out;
  EXPECT_NEAR(std::acos(kin.probe_axis(q).dot(z4)), M_PI / 4, 1e-9);
  EXPECT_EQ(kin.passive_angles_for_axis(qa, -z4, ref, out), WristIkStatus::kUnreachable);
  q << qa, out;
  EXPECT_NEAR(std::acos(kin.probe_axis(q).dot(z4)), 3 * M_PI / 4, 1e-9);
  // Invalid input leaves the output untouched.
  out.setConstant(7.0);
  EXPECT_EQ(kin.passive_angles_for_axis(qa, Eigen::Vector3d::Zero(), ref, out), WristIkStatus::kInvalidInput);
  EXPECT_EQ(kin.passive_angles_for_axis(qa, Eigen::Vector3d(NAN, 0, 0), ref, out), WristIkStatus::kInvalidInput);
  EXPECT_EQ(out, Eigen::Vector3d::Constant(7.0));
}

TEST_F(KinematicsTest, CopiedKinematicsOwnsItsChain) {
  Kinematics* original = new Kinematics(model);
  Kinematics copy(*original);
  delete original;  // the copy's solvers must not point into the deleted chain
  EXPECT_TRUE(copy.wrist_position(Eigen::Vector3d::Zero()).isApprox(Eigen::Vector3d(0.25, 0, -0.30)));
}

TEST(KinematicsConstruction, RejectsInvalidModel) {
  ApolloModel model;
  model.probe.mass_kg = -1.0;
  EXPECT_THROW(Kinematics{model}, ConfigError);
}

}  // namespace
}  // namespace freewrist
