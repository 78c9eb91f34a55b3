#include "freewrist/model/apollo_model.hpp"
#include "freewrist/angles.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>

namespace freewrist {
namespace {

constexpr double deg(double degrees) { return degrees_to_radians(degrees); }

// A slender rod of mass m and length l along the given axis of the link frame,
// centred at com: the textbook inertia m l^2 / 12 about its two transverse axes.
LinkInertia rod(double mass, const Eigen::Vector3d& com, int axis, double length, double radius) {
  LinkInertia link;
  link.mass_kg = mass;
  link.center_of_mass_m = com;
  const double transverse = mass * (3.0 * radius * radius + length * length) / 12.0;
  const double axial = 0.5 * mass * radius * radius;
  link.inertia_about_com_kg_m2 = Eigen::Vector3d::Constant(transverse).asDiagonal();
  link.inertia_about_com_kg_m2(axis, axis) = axial;
  return link;
}

// A thin ring of mass m and radius r centred at the frame's origin, its
// symmetry axis along the given axis: m r^2 about it, m r^2 / 2 across.
LinkInertia ring(double mass, int axis, double radius) {
  LinkInertia link;
  link.mass_kg = mass;
  link.inertia_about_com_kg_m2 = Eigen::Vector3d::Constant(0.5 * mass * radius * radius).asDiagonal();
  link.inertia_about_com_kg_m2(axis, axis) = mass * radius * radius;
  return link;
}

[[noreturn]] void fail(const std::string& field, const std::string& reason) {
  throw ConfigError("ApolloModel." + field + ": " + reason);
}

void require_finite(double value, const std::string& field) {
  if (!std::isfinite(value)) fail(field, "must be finite (got " + std::to_string(value) + ")");
}

void require_finite(const Eigen::Ref<const Eigen::MatrixXd>& value, const std::string& field) {
  if (!value.allFinite()) fail(field, "must be finite");
}

// Plausibility bounds of a table-top arm (finite is not enough).
constexpr double kMaxLengthM = 10.0;
constexpr double kMaxProbeLengthM = 2.0;
constexpr double kMaxAngleRad = 2.0 * kPi;
constexpr double kMaxMassKg = 1000.0;
constexpr double kMaxInertiaKgM2 = 1000.0;
constexpr double kMaxVelocityRadS = 1000.0;
constexpr double kMaxTorqueNm = 10000.0;

void require_within(double value, double bound, const std::string& field, const char* unit) {
  if (!(std::abs(value) <= bound)) {
    std::ostringstream os;
    os << "must be within +-" << bound << " " << unit << ", got " << value;
    fail(field, os.str());
  }
}

std::string indexed(const char* name, int i, const char* member) {
  std::ostringstream os;
  os << name << '[' << i << "]." << member;
  return os.str();
}

// prefix: "links[0]." etc.
void validate_body(const LinkInertia& link, const std::string& prefix) {
  require_finite(link.mass_kg, prefix + "mass_kg");
  if (link.mass_kg < 0.0) fail(prefix + "mass_kg", "must be >= 0");
  require_within(link.mass_kg, kMaxMassKg, prefix + "mass_kg", "kg");
  require_finite(link.center_of_mass_m, prefix + "center_of_mass_m");
  if (link.center_of_mass_m.cwiseAbs().maxCoeff() > kMaxLengthM)
    fail(prefix + "center_of_mass_m", "must be within 10 m of its frame");
  const Eigen::Matrix3d& inertia = link.inertia_about_com_kg_m2;
  const std::string field = prefix + "inertia_about_com_kg_m2";
  require_finite(inertia, field);
  if (inertia.cwiseAbs().maxCoeff() > kMaxInertiaKgM2) fail(field, "entries must be within 1000 kg m^2");
  if ((inertia - inertia.transpose()).cwiseAbs().maxCoeff() > 1e-12) fail(field, "must be symmetric");
  // Physical consistency: positive semi-definite principal moments that obey the
  // triangle inequality (I1 + I2 >= I3).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(inertia, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d moments = eig.eigenvalues();
  if (moments.minCoeff() < -1e-12) fail(field, "must be positive semi-definite");
  if (moments(0) + moments(1) < moments(2) - 1e-12)
    fail(field, "principal moments violate the triangle inequality I1 + I2 >= I3");
}

}  // namespace

ApolloModel::ApolloModel() {
  // docs/model.md: the paper's Table 1 read correctly: (alpha_{i-1}, a_{i-1}, d_i, theta offset).
  dh = {{
      {0.0, 0.0, 0.0, 0.0},
      {kPi / 2.0, 0.0, 0.0, 0.0},
      {0.0, 0.25, 0.0, 0.0},
      {kPi / 2.0, 0.0, 0.30, 0.0},
      {-kPi / 4.0, 0.0, 0.0, 0.0},
      {-kPi / 2.0, 0.0, 0.0, 0.0},
  }};
  probe_tip_in_frame6_m = Eigen::Vector3d(0.0, 0.0, 0.25);

  // Plausible values for a light comanipulator (the paper gives none; see
  // docs/model.md). Link 1: the shoulder yaw housing, mass on the z1 axis.
  // Link 2: the 0.25 m upper arm along x2. Link 3: the 0.30 m forearm, which
  // runs from the elbow to W along -y3 (frame 4 is Rx(pi/2) Tz(0.30) of frame 3).
  links = {{
      rod(2.0, Eigen::Vector3d(0.0, 0.0, 0.05), 2, 0.10, 0.05),
      rod(1.2, Eigen::Vector3d(0.125, 0.0, 0.0), 0, 0.25, 0.03),
      rod(0.8, Eigen::Vector3d(0.0, -0.15, 0.0), 1, 0.30, 0.025),
  }};
  // The passive wrist (0.35 kg): two gimbal rings and the probe clamp, each
  // centred on W. Link 4: the outer ring (r = 4 cm) about x4; link 5: the inner
  // ring (r = 3 cm) about x5; link 6: the clamp, a short cylinder along z6.
  wrist_links = {{
      ring(0.15, 0, 0.04),
      ring(0.12, 0, 0.03),
      rod(0.08, Eigen::Vector3d::Zero(), 2, 0.06, 0.02),
  }};
  // The endocavity probe (0.25 kg, 0.30 m long with its handle, r = 1.5 cm):
  // its centre of mass sits towards the handle, 0.08 m from W along z6.
  probe = rod(0.25, Eigen::Vector3d(0.0, 0.0, 0.08), 2, 0.30, 0.015);

  // Position limits leave the nominal pose >= 60 deg from every stop.
  joint_limits = {{
      {deg(-150), deg(150), 2.0, 10.0},
      {deg(-120), deg(120), 2.0, 20.0},
      {deg(-135), deg(135), 2.0, 10.0},
      {deg(-180), deg(180), 6.0, 0.0},
      {deg(-180), deg(180), 6.0, 0.0},
      {deg(-180), deg(180), 6.0, 0.0},
  }};
  // Motor encoders 4096 counts x 4 (quadrature) through a 50:1 gear; the
  // passive wrist carries 14-bit absolute encoders.
  encoder_counts_per_rev = {{819200.0, 819200.0, 819200.0, 131072.0, 131072.0, 131072.0}};
  gravity_in_base_m_s2 = Eigen::Vector3d(0.0, 0.0, -9.81);
}

void ApolloModel::validate() const {
  for (int i = 0; i < kNumJoints; ++i) {
    const ModifiedDhRow& row = dh[i];
    require_finite(row.alpha_prev_rad, indexed("dh", i, "alpha_prev_rad"));
    require_finite(row.a_prev_m, indexed("dh", i, "a_prev_m"));
    require_finite(row.d_m, indexed("dh", i, "d_m"));
    require_finite(row.theta_offset_rad, indexed("dh", i, "theta_offset_rad"));
    // A table-top comanipulator: finite but absurd geometry (a 1e200 m link)
    // would only fail later, in some derived quantity's name.
    require_within(row.a_prev_m, kMaxLengthM, indexed("dh", i, "a_prev_m"), "m");
    require_within(row.d_m, kMaxLengthM, indexed("dh", i, "d_m"), "m");
    require_within(row.alpha_prev_rad, kMaxAngleRad, indexed("dh", i, "alpha_prev_rad"), "rad");
    require_within(row.theta_offset_rad, kMaxAngleRad, indexed("dh", i, "theta_offset_rad"), "rad");
  }
  // W is the common origin of frames 4, 5, 6: rows 5 and 6 must not translate.
  for (int i = 4; i < kNumJoints; ++i) {
    if (dh[i].a_prev_m != 0.0 || dh[i].d_m != 0.0)
      fail(indexed("dh", i, "a_prev_m/d_m"),
           "must be 0: the passive wrist axes must meet at W (a spherical wrist)");
  }
  require_finite(probe_tip_in_frame6_m, "probe_tip_in_frame6_m");
  if (probe_tip_in_frame6_m.norm() < 1e-3)
    fail("probe_tip_in_frame6_m", "the probe tip must be at least 1 mm from W");
  if (probe_tip_in_frame6_m.norm() > kMaxProbeLengthM)
    fail("probe_tip_in_frame6_m", "the probe tip must be within 2 m of W");

  for (int i = 0; i < kNumActiveJoints; ++i) validate_body(links[i], indexed("links", i, ""));
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const std::string name = indexed("wrist_links", i, "");
    validate_body(wrist_links[i], name);
    if (wrist_links[i].center_of_mass_m.norm() > 1e-9)
      fail(name + "center_of_mass_m",
           "must be at W (0, 0, 0): the gimbal is balanced, so that only the probe's weight has a moment about W");
  }
  validate_body(probe, "probe.");
  {
    // The tissue carries the probe's weight moment about W as m g . (s_c u):
    // that is exact only when the centre of mass is on the axis u.
    const Eigen::Vector3d axis = probe_tip_in_frame6_m.normalized();
    const Eigen::Vector3d c = probe.center_of_mass_m;
    const double off_axis = (c - c.dot(axis) * axis).norm();
    if (off_axis > 1e-9) {
      std::ostringstream os;
      os << "must lie on the probe axis W -> T (probe_tip_in_frame6_m); it is " << off_axis * 1e3 << " mm off it";
      fail("probe.center_of_mass_m", os.str());
    }
  }
  for (int i = 0; i < kNumJoints; ++i) {
    const JointLimits& lim = joint_limits[i];
    require_finite(lim.position_min_rad, indexed("joint_limits", i, "position_min_rad"));
    require_finite(lim.position_max_rad, indexed("joint_limits", i, "position_max_rad"));
    require_finite(lim.velocity_max_rad_s, indexed("joint_limits", i, "velocity_max_rad_s"));
    require_finite(lim.torque_max_nm, indexed("joint_limits", i, "torque_max_nm"));
    require_within(lim.position_min_rad, kMaxAngleRad, indexed("joint_limits", i, "position_min_rad"), "rad");
    require_within(lim.position_max_rad, kMaxAngleRad, indexed("joint_limits", i, "position_max_rad"), "rad");
    require_within(lim.velocity_max_rad_s, kMaxVelocityRadS, indexed("joint_limits", i, "velocity_max_rad_s"), "rad/s");
    require_within(lim.torque_max_nm, kMaxTorqueNm, indexed("joint_limits", i, "torque_max_nm"), "N m");
    if (!(lim.position_min_rad < lim.position_max_rad))
      fail(indexed("joint_limits", i, "position_min_rad"), "must be < position_max_rad");
    if (!(lim.velocity_max_rad_s > 0.0))
      fail(indexed("joint_limits", i, "velocity_max_rad_s"), "must be > 0");
    if (i < kNumActiveJoints && !(lim.torque_max_nm > 0.0))
      fail(indexed("joint_limits", i, "torque_max_nm"), "must be > 0 for a motorised joint");
    if (i >= kNumActiveJoints && lim.torque_max_nm != 0.0)
      fail(indexed("joint_limits", i, "torque_max_nm"), "must be 0: the wrist joints are passive");
  }
  for (int i = 0; i < kNumJoints; ++i) {
    const double counts = encoder_counts_per_rev[i];
    std::ostringstream field;
    field << "encoder_counts_per_rev[" << i << "]";
    require_finite(counts, field.str());
    if (!(counts >= 1.0)) fail(field.str(), "must be >= 1");
    if (counts > 1e12) fail(field.str(), "must be <= 1e12");
  }
  require_finite(gravity_in_base_m_s2, "gravity_in_base_m_s2");
  if (gravity_in_base_m_s2.norm() > 30.0)
    fail("gravity_in_base_m_s2", "norm must be <= 30 m/s^2 (check the units)");
}

double ApolloModel::passive_mass_kg() const {
  double mass = probe.mass_kg;
  for (const LinkInertia& link : wrist_links) mass += link.mass_kg;
  return mass;
}

double ApolloModel::probe_center_of_mass_distance_m() const {
  return probe.center_of_mass_m.dot(probe_tip_in_frame6_m.normalized());
}

double ApolloModel::encoder_resolution_rad(int joint_index) const {
  return 2.0 * kPi / encoder_counts_per_rev.at(static_cast<std::size_t>(joint_index));
}

Eigen::Vector3d NominalPose::active_joints_rad() {
  // Shoulder raised 40 deg, elbow -40 deg: W at (0.1915, 0, -0.1393) m, J_W
  // condition number 2.06 (the best the elbow offers), z4 horizontal, so the
  // probe axis +x sits in the middle of the wrist's reachable band.
  return Eigen::Vector3d(0.0, deg(40.0), deg(-40.0));
}

Vector6d NominalPose::joints_rad() {
  // The passive angles that put z6 (the probe) along +x of the base;
  // checked by tests/cpp/test_kinematics.cpp.
  Vector6d q;
  q << active_joints_rad(), 0.0, deg(-90.0), 0.0;
  return q;
}

Eigen::Vector3d NominalPose::probe_axis_in_base() { return Eigen::Vector3d::UnitX(); }

}  // namespace freewrist
