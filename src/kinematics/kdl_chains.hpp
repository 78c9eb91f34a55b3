// Private to freewrist::core (not installed): Apollo's kinematic chains in
// Orocos KDL, built from the modified-DH table of an ApolloModel. Kinematics
// reads its fixed placements from them once; tests/cpp/test_rt_dynamics.cpp
// and bench/bench_rt.cpp run KDL's own solvers on them as the reference.
#pragma once

#include <kdl/chain.hpp>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

/// Joints 1-3 with their links' inertias, then a fixed segment to W carrying
/// the passive mass (ApolloModel::passive_mass_kg: wrist links and probe).
KDL::Chain apollo_arm_chain(const ApolloModel& model);
/// Joints 1-6 with their links' inertias (wrist_links for 4-6), then a fixed
/// segment to the probe tip carrying the probe's.
KDL::Chain apollo_full_chain(const ApolloModel& model);

}  // namespace freewrist
