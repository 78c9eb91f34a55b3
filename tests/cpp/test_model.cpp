// ApolloModel: defaults are valid, every invalid field is named.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

// Expects validate() to throw a ConfigError whose message contains `field`.
template <class Mutate>
void expect_rejected(Mutate mutate, const std::string& field) {
  ApolloModel model;
  mutate(model);
  try {
    model.validate();
    FAIL() << "accepted an invalid " << field;
  } catch (const ConfigError& error) {
    EXPECT_NE(std::string(error.what()).find(field), std::string::npos) << error.what();
  }
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(ApolloModel, DefaultIsValidAndMatchesDesignTable) {
  const ApolloModel model;
  EXPECT_NO_THROW(model.validate());
  EXPECT_DOUBLE_EQ(model.dh[2].a_prev_m, 0.25);
  EXPECT_DOUBLE_EQ(model.dh[3].d_m, 0.30);
  EXPECT_DOUBLE_EQ(model.dh[4].alpha_prev_rad, -M_PI / 4);
  EXPECT_DOUBLE_EQ(model.probe_length_m(), 0.25);
  EXPECT_NEAR(model.encoder_resolution_rad(0), 2 * M_PI / 819200.0, 1e-18);
}

TEST(ApolloModel, RejectsNonFiniteNegativeAndInconsistentFields) {
  expect_rejected([](ApolloModel& m) { m.dh[1].alpha_prev_rad = kNaN; }, "dh[1].alpha_prev_rad");
  expect_rejected([](ApolloModel& m) { m.dh[2].a_prev_m = kInf; }, "dh[2].a_prev_m");
  expect_rejected([](ApolloModel& m) { m.dh[4].d_m = 0.01; }, "dh[4]");
  expect_rejected([](ApolloModel& m) { m.probe_tip_in_frame6_m.setZero(); }, "probe_tip_in_frame6_m");
  expect_rejected([](ApolloModel& m) { m.probe_tip_in_frame6_m(0) = kNaN; }, "probe_tip_in_frame6_m");
  expect_rejected([](ApolloModel& m) { m.links[0].mass_kg = -1.0; }, "links[0].mass_kg");
  expect_rejected([](ApolloModel& m) { m.links[1].center_of_mass_m(2) = kInf; }, "links[1].center_of_mass_m");
  expect_rejected([](ApolloModel& m) { m.links[2].inertia_about_com_kg_m2(0, 1) = 0.1; },
                  "links[2].inertia_about_com_kg_m2");
  expect_rejected([](ApolloModel& m) { m.links[2].inertia_about_com_kg_m2(0, 0) = -1.0; },
                  "links[2].inertia_about_com_kg_m2");
  expect_rejected(
      [](ApolloModel& m) { m.links[0].inertia_about_com_kg_m2 = Eigen::Vector3d(1.0, 1.0, 5.0).asDiagonal(); },
      "triangle inequality");
  expect_rejected([](ApolloModel& m) { m.probe.mass_kg = -0.1; }, "probe.mass_kg");
  expect_rejected([](ApolloModel& m) { m.wrist_links[1].mass_kg = kNaN; }, "wrist_links[1].mass_kg");
  expect_rejected([](ApolloModel& m) { m.wrist_links[2].inertia_about_com_kg_m2(1, 1) = -1.0; },
                  "wrist_links[2].inertia_about_com_kg_m2");
  expect_rejected([](ApolloModel& m) { m.wrist_links[0].center_of_mass_m.x() = 0.01; },
                  "wrist_links[0].center_of_mass_m");
  expect_rejected([](ApolloModel& m) { m.probe.center_of_mass_m.x() = 0.002; }, "probe.center_of_mass_m");
  expect_rejected([](ApolloModel& m) { m.probe_tip_in_frame6_m = Eigen::Vector3d(0.01, 0.0, 0.3); },
                  "probe.center_of_mass_m");
  expect_rejected([](ApolloModel& m) { m.joint_limits[1].position_min_rad = 3.0; }, "joint_limits[1].position_min_rad");
  expect_rejected([](ApolloModel& m) { m.joint_limits[0].velocity_max_rad_s = 0.0; },
                  "joint_limits[0].velocity_max_rad_s");
  expect_rejected([](ApolloModel& m) { m.joint_limits[2].torque_max_nm = -1.0; }, "joint_limits[2].torque_max_nm");
  expect_rejected([](ApolloModel& m) { m.joint_limits[4].torque_max_nm = 1.0; }, "joint_limits[4].torque_max_nm");
  expect_rejected([](ApolloModel& m) { m.encoder_counts_per_rev[5] = 0.0; }, "encoder_counts_per_rev[5]");
  expect_rejected([](ApolloModel& m) { m.gravity_in_base_m_s2(2) = kNaN; }, "gravity_in_base_m_s2");
  expect_rejected([](ApolloModel& m) { m.gravity_in_base_m_s2(2) = -981.0; }, "gravity_in_base_m_s2");
}

TEST(NominalPose, IsFarFromJointLimits) {
  const ApolloModel model;
  const Vector6d q = NominalPose::joints_rad();
  for (int i = 0; i < kNumJoints; ++i) {
    const double margin = std::min(q(i) - model.joint_limits[i].position_min_rad,
                                   model.joint_limits[i].position_max_rad - q(i));
    EXPECT_GE(margin, 60.0 * M_PI / 180.0) << "joint " << i + 1;
  }
}

}  // namespace
}  // namespace freewrist
