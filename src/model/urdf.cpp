#include "freewrist/model/urdf.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>

#include <Eigen/Geometry>

namespace freewrist {
namespace {

std::string num(double v) {
  if (v == 0.0) return "0";  // also -0
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::string vec(const Eigen::Vector3d& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

std::string origin(const Eigen::Vector3d& xyz, const Eigen::Matrix3d& R) {
  return "<origin xyz=\"" + vec(xyz) + "\" rpy=\"" + vec(rotation_to_rpy(R)) + "\"/>";
}

// Modified DH: frame i in frame i-1 at q = 0 is Rx(alpha) Tx(a) Rz(offset) Tz(d).
void dh_placement(const ModifiedDhRow& row, Eigen::Matrix3d& R, Eigen::Vector3d& p) {
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(row.alpha_prev_rad, Eigen::Vector3d::UnitX()).toRotationMatrix();
  R = Rx * Eigen::AngleAxisd(row.theta_offset_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p = Rx * Eigen::Vector3d(row.a_prev_m, 0.0, row.d_m);
}

void inertial(std::ostringstream& os, const LinkInertia& body) {
  const Eigen::Matrix3d& I = body.inertia_about_com_kg_m2;
  if (body.mass_kg == 0.0 && I.isZero(0.0)) return;
  os << "    <inertial>\n"
     << "      " << origin(body.center_of_mass_m, Eigen::Matrix3d::Identity()) << "\n"
     << "      <mass value=\"" << num(body.mass_kg) << "\"/>\n"
     << "      <inertia ixx=\"" << num(I(0, 0)) << "\" ixy=\"" << num(I(0, 1)) << "\" ixz=\"" << num(I(0, 2))
     << "\" iyy=\"" << num(I(1, 1)) << "\" iyz=\"" << num(I(1, 2)) << "\" izz=\"" << num(I(2, 2)) << "\"/>\n"
     << "    </inertial>\n";
}

// A cylinder of the given radius from a to b (link frame): URDF cylinders lie along z of their origin.
void cylinder(std::ostringstream& os, const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
  const Eigen::Vector3d d = b - a;
  if (d.norm() < 1e-6) return;
  const Eigen::Matrix3d R = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), d).toRotationMatrix();
  os << "    <visual>\n"
     << "      " << origin(0.5 * (a + b), R) << "\n"
     << "      <geometry><cylinder radius=\"" << num(radius) << "\" length=\"" << num(d.norm()) << "\"/></geometry>\n"
     << "    </visual>\n";
}

void fixed_joint(std::ostringstream& os, const std::string& name, const std::string& parent, const std::string& child,
                 const Eigen::Vector3d& xyz, const Eigen::Matrix3d& R) {
  os << "  <joint name=\"" << name << "\" type=\"fixed\">\n"
     << "    <parent link=\"" << parent << "\"/>\n    <child link=\"" << child << "\"/>\n"
     << "    " << origin(xyz, R) << "\n  </joint>\n";
}

}  // namespace

Eigen::Vector3d rotation_to_rpy(const Eigen::Matrix3d& R) {
  const double cos_pitch = std::hypot(R(0, 0), R(1, 0));
  const double pitch = std::atan2(-R(2, 0), cos_pitch);
  if (cos_pitch < 1e-12) {  // gimbal lock: roll and yaw turn about the same axis; put it all in yaw
    return Eigen::Vector3d(0.0, pitch, std::atan2(-R(0, 1), R(1, 1)));
  }
  return Eigen::Vector3d(std::atan2(R(2, 1), R(2, 2)), pitch, std::atan2(R(1, 0), R(0, 0)));
}

std::string to_urdf(const ApolloModel& model, const UrdfOptions& options) {
  model.validate();
  std::ostringstream os;
  os << "<?xml version=\"1.0\"?>\n"
     << "<!-- Apollo, the free-wrist comanipulator, exported from freewrist's ApolloModel (docs/model.md).\n"
     << "     Link i is modified-DH frame i; joints 4-6 are the passive wrist (no actuator: effort 0).\n"
     << "     wrist_centre is W, probe_tip is T. Units: m, kg, kg m^2, rad, rad/s, N m. -->\n"
     << "<robot name=\"" << options.robot_name << "\">\n"
     << "  <link name=\"base_link\"/>\n";

  std::array<Eigen::Matrix3d, kNumJoints> R;
  std::array<Eigen::Vector3d, kNumJoints> p;
  for (int i = 0; i < kNumJoints; ++i) dh_placement(model.dh[i], R[i], p[i]);

  for (int i = 0; i < kNumJoints; ++i) {
    const std::string link = "link" + std::to_string(i + 1);
    const std::string parent = i == 0 ? "base_link" : "link" + std::to_string(i);
    const JointLimits& lim = model.joint_limits[i];
    os << "  <joint name=\"joint" << i + 1 << "\" type=\"revolute\">\n"
       << "    <parent link=\"" << parent << "\"/>\n    <child link=\"" << link << "\"/>\n"
       << "    " << origin(p[i], R[i]) << "\n"
       << "    <axis xyz=\"0 0 1\"/>\n"
       << "    <limit lower=\"" << num(lim.position_min_rad) << "\" upper=\"" << num(lim.position_max_rad)
       << "\" effort=\"" << num(lim.torque_max_nm) << "\" velocity=\"" << num(lim.velocity_max_rad_s) << "\"/>\n"
       << "  </joint>\n";
    os << "  <link name=\"" << link << "\">\n";
    inertial(os, i < kNumActiveJoints ? model.links[i] : model.wrist_links[i - kNumActiveJoints]);
    if (options.visuals && i + 1 < kNumJoints) cylinder(os, Eigen::Vector3d::Zero(), p[i + 1], 0.02);
    os << "  </link>\n";
  }
  // W: frame 4 at q4 = 0, fixed to link3 (what the arm's kinematics call the wrist centre).
  fixed_joint(os, "wrist_centre_joint", "link3", "wrist_centre", p[3], R[3]);
  os << "  <link name=\"wrist_centre\"/>\n";
  fixed_joint(os, "probe_joint", "link6", "probe", Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  os << "  <link name=\"probe\">\n";
  inertial(os, model.probe);
  if (options.visuals) cylinder(os, Eigen::Vector3d::Zero(), model.probe_tip_in_frame6_m, 0.01);
  os << "  </link>\n";
  fixed_joint(os, "probe_tip_joint", "probe", "probe_tip", model.probe_tip_in_frame6_m, Eigen::Matrix3d::Identity());
  os << "  <link name=\"probe_tip\"/>\n";

  if (options.ros2_control) {
    os << "  <ros2_control name=\"" << options.robot_name << "_system\" type=\"system\">\n"
       << "    <hardware>\n      <plugin>" << options.hardware_plugin << "</plugin>\n    </hardware>\n";
    for (int i = 0; i < kNumJoints; ++i) {
      os << "    <joint name=\"joint" << i + 1 << "\">\n";
      if (i < kNumActiveJoints) {
        const double tau = model.joint_limits[i].torque_max_nm;
        os << "      <command_interface name=\"effort\">\n"
           << "        <param name=\"min\">" << num(-tau) << "</param>\n"
           << "        <param name=\"max\">" << num(tau) << "</param>\n"
           << "      </command_interface>\n";
      }
      os << "      <state_interface name=\"position\"/>\n      <state_interface name=\"velocity\"/>\n";
      if (i < kNumActiveJoints) os << "      <state_interface name=\"effort\"/>\n";
      os << "    </joint>\n";
    }
    os << "  </ros2_control>\n";
  }
  os << "</robot>\n";
  return os.str();
}

}  // namespace freewrist
