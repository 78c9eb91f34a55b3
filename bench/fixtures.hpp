// Environments the benchmarks share.
#pragma once

#include <memory>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/sim/tissue.hpp"

namespace freewrist {
namespace bench {

/// foam_phantom-like: two faces 4 cm apart around the orifice 0.2 m from W.
inline std::shared_ptr<TissueEnvironment> two_rings() {
  const Eigen::Vector3d W0 = Kinematics(ApolloModel{}).wrist_position(NominalPose::active_joints_rad());
  const Eigen::Vector3d u = NominalPose::probe_axis_in_base();
  auto env = std::make_shared<TissueEnvironment>(TissueEnvironmentConfig{});
  for (double depth : {0.18, 0.22}) {
    RingConfig ring;
    ring.name = depth < 0.2 ? "front" : "back";
    ring.anchor.rest_point_m = W0 + depth * u;
    ring.law.stiffness_n_m = Eigen::Vector3d(400.0, 0.0, 400.0).asDiagonal();
    env->add_ring(ring);
  }
  return env;
}

}  // namespace bench
}  // namespace freewrist
