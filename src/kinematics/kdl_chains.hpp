// Private to freewrist::core (not installed): Apollo's kinematic chains in
// Orocos KDL, built from the modified-DH table of an ApolloModel. Kinematics
// reads its fixed placements from them once; tests/cpp/test_rt_dynamics.cpp
// and bench/bench_rt.cpp run KDL's own solvers on them as the reference.
#pragma once

#include <kdl/chain.hpp>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

/// Joints 1-3, then a fixed segment to W carrying the wrist payload (link inertias included).
KDL::Chain apollo_arm_chain(const ApolloModel& model);
/// Joints 1-6 (no inertias), then a fixed segment to the probe tip.
KDL::Chain apollo_full_chain(const ApolloModel& model);

}  // namespace freewrist
