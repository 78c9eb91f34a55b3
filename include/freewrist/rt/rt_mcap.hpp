// freewrist's MCAP log: what a session recorded, readable by Foxglove (a 3-D
// panel, plots, the event log) and by `freewrist replay` (docs/logs.md).
//
// JSON-encoded messages with "jsonschema" schemas; Foxglove's well-known
// types where one fits (foxglove.FrameTransforms, foxglove.SceneUpdate,
// foxglove.Log), freewrist's own for the rest:
//   /joint_states      freewrist.JointStates    q1..q6 (rad), qd (rad/s), tau (N m)
//   /freewrist/tick    freewrist.Tick           W, T, set-points, J and its condition,
//                                               mode, fault, move, estimator status, timing
//   /tf                foxglove.FrameTransforms base_link -> link1 .. link6 -> probe -> probe_tip
//                                               (the URDF's links: ApolloModel::to_urdf)
//   /freewrist/scene   foxglove.SceneUpdate     the probe (W -> T), W's set-point, the tip's
//                                               target, the estimated rotation centre, and
//                                               (once, at the start) the tissue rings
//   /freewrist/events  foxglove.Log             mode changes, faults, script steps, ...
// Positions in the robot base frame (frame id "base_link"), metres. Log times
// are the session's clock (t = 0 at the start) plus the wall-clock time of
// the start, in nanoseconds; freewrist.Tick also carries t_s.
//
// RtMcapLog runs on the log writer's thread (not real-time: it allocates).
// Python writes the same topics and schemas (python/freewrist/logs.py reads
// the schemas from here through the bindings: one definition).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/rt/mcap_writer.hpp"
#include "freewrist/rt/rt_log.hpp"

namespace freewrist {

struct McapSchemaDefinition {
  std::string name;         // e.g. "foxglove.SceneUpdate"
  std::string json_schema;  // the "jsonschema" document
};

/// The schemas of the log, one per topic, in the order of mcap_topics().
const std::vector<McapSchemaDefinition>& mcap_schemas();
/// The topics, one per schema.
const std::vector<std::string>& mcap_topics();

/// A tissue ring drawn as a circle (base frame).
struct SceneRing {
  std::string name;
  Eigen::Vector3d O_centre_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_normal = Eigen::Vector3d::UnitX();  // the canal axis through it
  double radius_m = 0.01;
};

/// What the session's scene holds besides the robot (static, written once).
struct McapScene {
  std::vector<SceneRing> rings;
  std::string description;  // e.g. the scenario's name
};

/// The instantaneous centre of rotation of the probe for lateral motions of W:
/// W + s u with s = -L tr(M) / |M|_F^2, M = (x, z block of I_J) - I; NaN when
/// |M|_F^2 < 1e-6 (no finite centre). As freewrist.tissue.instantaneous_centre.
Eigen::Vector3d instantaneous_centre(const Eigen::Matrix3d& I_J, const Eigen::Vector3d& O_W,
                                     const Eigen::Vector3d& O_axis, double probe_length_m) noexcept;

class RtMcapLog {
 public:
  /// Opens path (ConfigError naming it when it cannot) and writes the schemas,
  /// the channels (metadata: comment) and the static scene.
  RtMcapLog(const std::string& path, const ApolloModel& model, const McapScene& scene, const std::string& comment,
            std::uint64_t start_epoch_ns);
  void write(const RtLogRecord& record);
  void write(const RtEvent& event);
  /// Finishes the file; false if a write failed.
  bool close();
  std::uint64_t records_written() const noexcept { return records_; }

 private:
  std::uint64_t time_ns(double t_s) const noexcept;
  std::unique_ptr<McapWriter> writer_;
  Kinematics kinematics_;
  McapScene scene_;
  std::vector<std::uint16_t> channels_;
  std::uint64_t start_epoch_ns_ = 0;
  std::uint64_t records_ = 0;
  std::string buffer_;
};

}  // namespace freewrist
