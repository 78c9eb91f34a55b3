#include "kdl_chains.hpp"

#include <string>

#include <kdl/frames.hpp>
#include <kdl/segment.hpp>

namespace freewrist {
namespace {

// Modified DH with KDL (docs/build.md): KDL applies a segment's joint before its
// tip frame, so the revolute axis must be z of the DH frame, placed at its origin.
KDL::Segment dh_segment(const ModifiedDhRow& row, const std::string& name, const KDL::RigidBodyInertia& inertia) {
  const KDL::Frame f = KDL::Frame::DH_Craig1989(row.a_prev_m, row.alpha_prev_rad, row.d_m, row.theta_offset_rad);
  return KDL::Segment(name, KDL::Joint(name, f.p, f.M.UnitZ(), KDL::Joint::RotAxis), f, inertia);
}

KDL::RigidBodyInertia to_kdl(const LinkInertia& link) {
  const Eigen::Matrix3d& i = link.inertia_about_com_kg_m2;
  return KDL::RigidBodyInertia(
      link.mass_kg, KDL::Vector(link.center_of_mass_m.x(), link.center_of_mass_m.y(), link.center_of_mass_m.z()),
      KDL::RotationalInertia(i(0, 0), i(1, 1), i(2, 2), i(0, 1), i(0, 2), i(1, 2)));
}

}  // namespace

KDL::Chain apollo_arm_chain(const ApolloModel& model) {
  KDL::Chain chain;
  for (int i = 0; i < kNumActiveJoints; ++i)
    chain.addSegment(dh_segment(model.dh[i], "joint" + std::to_string(i + 1), to_kdl(model.links[i])));
  // Frame 3 -> W (frame 4 at q4 = 0). W lies on the q4 axis, so it does not move with q4.
  const ModifiedDhRow& row4 = model.dh[3];
  const KDL::Frame to_wrist =
      KDL::Frame::DH_Craig1989(row4.a_prev_m, row4.alpha_prev_rad, row4.d_m, row4.theta_offset_rad);
  chain.addSegment(KDL::Segment("wrist_centre", KDL::Joint(KDL::Joint::Fixed), to_wrist,
                                KDL::RigidBodyInertia(model.passive_mass_kg())));
  return chain;
}

KDL::Chain apollo_full_chain(const ApolloModel& model) {
  KDL::Chain chain;
  for (int i = 0; i < kNumJoints; ++i) {
    const LinkInertia& link = i < kNumActiveJoints ? model.links[i] : model.wrist_links[i - kNumActiveJoints];
    chain.addSegment(dh_segment(model.dh[i], "joint" + std::to_string(i + 1), to_kdl(link)));
  }
  // The probe: fixed to frame 6, its tip frame at T (KDL expresses a
  // segment's inertia in its tip frame: the centre of mass relative to T).
  const Eigen::Vector3d& tip = model.probe_tip_in_frame6_m;
  LinkInertia probe = model.probe;
  probe.center_of_mass_m -= tip;
  chain.addSegment(KDL::Segment("probe_tip", KDL::Joint(KDL::Joint::Fixed),
                                KDL::Frame(KDL::Vector(tip.x(), tip.y(), tip.z())), to_kdl(probe)));
  return chain;
}

}  // namespace freewrist
