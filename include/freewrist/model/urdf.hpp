// The Apollo model as URDF, for the tools of the field (ROS 2, ros2_control,
// Pinocchio, RViz, Foxglove), from the one ApolloModel (docs/model.md).
//
// Links base_link, link1..link6, probe, probe_tip, wrist_centre; revolute
// joints joint1..joint6 about z of their modified-DH frames (link i's frame is
// DH frame i), their limits from ApolloModel::joint_limits; each link's
// inertial is its LinkInertia (links 1-3, the passive wrist's links 4-6, the
// probe fixed to link6); probe_tip sits at T, wrist_centre (fixed to link3)
// at W. Simple cylinders as visuals. A <ros2_control> block names the
// interfaces: joints 1-3 command effort (bounded by their torque limits) and
// state position, velocity, effort; the passive joints 4-6 state position and
// velocity only. Numbers are written with 17 significant digits, so a parser
// rebuilds the model to ~1e-16.
#pragma once

#include <string>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

struct UrdfOptions {
  std::string robot_name = "apollo";
  /// The ros2_control hardware plugin (a real robot replaces the mock).
  std::string hardware_plugin = "mock_components/GenericSystem";
  bool ros2_control = true;
  bool visuals = true;
};

/// The model as a URDF document (validates the model: ConfigError).
std::string to_urdf(const ApolloModel& model, const UrdfOptions& options = UrdfOptions{});

/// URDF's rpy (fixed axes X, Y, Z: R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation.
Eigen::Vector3d rotation_to_rpy(const Eigen::Matrix3d& R);

}  // namespace freewrist
