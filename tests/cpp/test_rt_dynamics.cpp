// The fixed-size recursions of Kinematics (forward kinematics, J_W,
// Newton-Euler, composite inertia), the combined dynamics() call used by
// the simulated plant and the one-pass kinematics() of a tick, against KDL's own solvers on the chains
// Kinematics reads its placements from (src/kinematics/kdl_chains.hpp), and against each other, at random states.
#include <gtest/gtest.h>

#include <random>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include "freewrist/kinematics/kinematics.hpp"
#include "kdl_chains.hpp"

namespace freewrist {
namespace {

Eigen::Vector3d to_eigen(const KDL::Vector& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

struct KdlReference {
  explicit KdlReference(const Kinematics& kin, const Eigen::Vector3d& gravity)
      : arm(apollo_arm_chain(kin.model())),
        full(apollo_full_chain(kin.model())),
        arm_fk(arm),
        full_fk(full),
        jacobian(arm),
        dynamics(arm, KDL::Vector(gravity.x(), gravity.y(), gravity.z())),
        full_dynamics(full, KDL::Vector(gravity.x(), gravity.y(), gravity.z())) {}
  KDL::Chain arm, full;  // before the solvers: they keep a reference to their chain
  KDL::ChainFkSolverPos_recursive arm_fk, full_fk;
  KDL::ChainJntToJacSolver jacobian;
  KDL::ChainDynParam dynamics;
  KDL::ChainDynParam full_dynamics;  // the whole chain, every body with its own inertia
};

KDL::JntArray joints(const Eigen::VectorXd& q) {
  KDL::JntArray out(static_cast<unsigned int>(q.size()));
  for (Eigen::Index i = 0; i < q.size(); ++i) out(static_cast<unsigned int>(i)) = q(i);
  return out;
}

class DynamicsAgainstKdl : public ::testing::TestWithParam<int> {};

TEST_P(DynamicsAgainstKdl, EveryQuantityMatchesKdlsSolvers) {
  ApolloModel model;
  if (GetParam() == 1) {
    // Another plausible robot: heavier payload, offsets, tilted gravity, a longer probe.
    model.probe.mass_kg = 0.75;  // a heavier probe: 1.1 kg passive
    model.wrist_links[0].center_of_mass_m.setZero();
    model.dh[1].theta_offset_rad = 0.3;
    model.dh[2].d_m = 0.02;
    model.links[1].center_of_mass_m = Eigen::Vector3d(0.1, 0.01, -0.02);
    model.probe_tip_in_frame6_m = Eigen::Vector3d(0.01, 0.0, 0.3);
    model.probe.center_of_mass_m = 0.4 * model.probe_tip_in_frame6_m;  // on the new axis
    model.gravity_in_base_m_s2 = Eigen::Vector3d(0.5, -0.3, -9.8);
  }
  Kinematics kin(model);
  KdlReference ref(kin, model.gravity_in_base_m_s2);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> angle(-3.0, 3.0), speed(-2.0, 2.0);
  for (int trial = 0; trial < 300; ++trial) {
    Vector6d q;
    for (int i = 0; i < 6; ++i) q(i) = angle(rng);
    const Eigen::Vector3d qa = q.head<3>(), qd(speed(rng), speed(rng), speed(rng));
    const KDL::JntArray q_arm = joints(qa), q_full = joints(q), qd_arm = joints(qd);

    KDL::Frame frame;
    ref.arm_fk.JntToCart(q_arm, frame);
    EXPECT_LT((kin.wrist_position(qa) - to_eigen(frame.p)).norm(), 1e-15);
    ref.full_fk.JntToCart(q_full, frame);
    EXPECT_LT((kin.tip_position(q) - to_eigen(frame.p)).norm(), 1e-15);
    for (int i = 1; i <= 7; ++i) {
      ref.full_fk.JntToCart(q_full, frame, i);
      const Eigen::Isometry3d ours = kin.frame_in_base(q, i);
      EXPECT_LT((ours.translation() - to_eigen(frame.p)).norm(), 1e-15) << "frame " << i;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(ours.linear()(r, c), frame.M(r, c), 1e-15) << "frame " << i;
    }

    KDL::Jacobian J(3);
    ref.jacobian.JntToJac(q_arm, J);
    const Eigen::Matrix3d J_W = kin.wrist_jacobian(qa);
    EXPECT_LT((J_W - J.data.topRows<3>()).cwiseAbs().maxCoeff(), 1e-15);

    KDL::JntArray g(3), c(3);
    ref.dynamics.JntToGravity(q_arm, g);
    ref.dynamics.JntToCoriolis(q_arm, qd_arm, c);
    KDL::JntSpaceInertiaMatrix M(3);
    ref.dynamics.JntToMass(q_arm, M);
    EXPECT_LT((kin.gravity_torque(qa) - g.data).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LT((kin.coriolis_torque(qa, qd) - c.data).cwiseAbs().maxCoeff(), 1e-13);
    const Eigen::Matrix3d M_ours = kin.mass_matrix(qa);
    EXPECT_LT((M_ours - M.data).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_EQ(M_ours, M_ours.transpose());

    // The whole chain (links 4-6 and the probe with their own inertias).
    KDL::JntArray g6(6);
    ref.full_dynamics.JntToGravity(q_full, g6);
    KDL::JntSpaceInertiaMatrix M6(6);
    ref.full_dynamics.JntToMass(q_full, M6);
    EXPECT_LT((kin.chain_gravity_torque(q) - g6.data).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LT((kin.chain_mass_matrix(q) - M6.data).cwiseAbs().maxCoeff(), 1e-14);

    // The combined call equals the separate ones.
    ArmDynamics d;
    kin.dynamics(qa, qd, d);
    EXPECT_LT((d.mass_matrix - M_ours).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LT((d.bias_torque - (kin.coriolis_torque(qa, qd) + kin.gravity_torque(qa))).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_EQ(d.wrist_jacobian, J_W);
    EXPECT_EQ(d.O_W, kin.wrist_position(qa));
    // And the tick's one-pass kinematics equals the four calls.
    ArmKinematics a;
    kin.kinematics(q, a);
    EXPECT_EQ(a.O_W, kin.wrist_position(qa));
    EXPECT_EQ(a.O_T, kin.tip_position(q));
    EXPECT_EQ(a.wrist_jacobian, kin.wrist_jacobian(qa));
    EXPECT_EQ(a.gravity_torque, kin.gravity_torque(qa));
  }
}

INSTANTIATE_TEST_SUITE_P(Models, DynamicsAgainstKdl, ::testing::Values(0, 1));

TEST(Dynamics, CombinedCallPropagatesNonFiniteInput) {
  Kinematics kin{ApolloModel{}};
  ArmDynamics d;
  kin.dynamics(Eigen::Vector3d(NAN, 0.0, 0.0), Eigen::Vector3d::Zero(), d);
  EXPECT_FALSE(d.bias_torque.allFinite());
}

}  // namespace
}  // namespace freewrist
