#include "freewrist/rt/rt_mcap.hpp"
#include "freewrist/angles.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Geometry>

#include "freewrist/linalg.hpp"

namespace freewrist {
namespace {

// ---------------------------------------------------------------- schemas
// Foxglove's well-known types (the fields this log writes; Foxglove
// recognises the type by the schema's name) and freewrist's own.

const char* kTime = R"json({"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}})json";
const char* kVector3 = R"json({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}})json";
const char* kQuaternion = R"json({"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}})json";
const char* kColor = R"json({"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}})json";

std::string replace_all(std::string text, const std::string& key, const std::string& value) {
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + value.size()))
    text.replace(at, key.size(), value);
  return text;
}

std::string expand(const std::string& schema) {
  std::string s = replace_all(schema, "$TIME", kTime);
  s = replace_all(s, "$VEC3", kVector3);
  s = replace_all(s, "$QUAT", kQuaternion);
  s = replace_all(s, "$POSE", std::string(R"json({"type":"object","properties":{"position":)json") + kVector3 +
                                  R"(,"orientation":)" + kQuaternion + "}}");
  return replace_all(s, "$COLOR", kColor);
}

std::vector<McapSchemaDefinition> make_schemas() {
  const std::string joint_states = R"json({"title":"freewrist.JointStates","description":"Joint states of Apollo (as sensor_msgs/JointState): joints 1-3 motorised, 4-6 the passive wrist","type":"object","properties":{
"timestamp":$TIME,
"name":{"type":"array","items":{"type":"string"}},
"position":{"type":"array","items":{"type":"number"},"description":"rad"},
"velocity":{"type":"array","items":{"type":["number","null"]},"description":"rad/s, filtered; null where not measured (the passive joints)"},
"effort":{"type":"array","items":{"type":"number"},"description":"N m commanded; 0 on the passive joints"}}})json";
  const std::string tick = R"json({"title":"freewrist.Tick","description":"One logged control tick of freewrist (base frame, SI units)","type":"object","properties":{
"timestamp":$TIME,
"t_s":{"type":"number","description":"the tick's scheduled time since the start of the session, s"},
"t_wake_s":{"type":"number"},"latency_us":{"type":"number"},"compute_us":{"type":"number"},
"mode":{"type":"string","enum":["DISABLED","FREE","LOCKED","ADJUSTMENT","FAULT"]},
"fault":{"type":"string"},"status":{"type":"string"},"move":{"type":"string"},
"estimator_fallback":{"type":"boolean"},
"O_W":$VEC3,"O_T":$VEC3,"O_W_setpoint":$VEC3,"O_T_setpoint":$VEC3,"O_force_at_W":$VEC3,
"tau_command":{"type":"array","items":{"type":"number"},"description":"N m, joints 1-3"},
"I_J":{"type":"array","items":{"type":"number"},"minItems":9,"maxItems":9,"description":"the J targeting uses, insertion frame, row-major"},
"J_condition":{"type":["number","null"],"description":"2-norm condition number of I_J"},
"O_rotation_centre":{"type":["object","null"],"description":"instantaneous centre of rotation from I_J (null: none finite)"},
"estimator":{"type":["object","null"],"properties":{"status":{"type":"string"},"updates_applied":{"type":"integer"},"skipped":{"type":"integer"},"rejected":{"type":"integer"},"innovation_m":{"type":["number","null"]}}}}})json";
  const std::string transforms = R"json({"title":"foxglove.FrameTransforms","description":"An array of FrameTransform messages","type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{
"timestamp":$TIME,"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":$VEC3,"rotation":$QUAT}}}}})json";
  const std::string scene = R"json({"title":"foxglove.SceneUpdate","description":"An update to the entities displayed in a 3D scene","type":"object","properties":{
"deletions":{"type":"array","items":{"type":"object","properties":{"timestamp":$TIME,"type":{"type":"integer"},"id":{"type":"string"}}}},
"entities":{"type":"array","items":{"type":"object","properties":{
"timestamp":$TIME,"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":$TIME,"frame_locked":{"type":"boolean"},
"metadata":{"type":"array","items":{"type":"object","properties":{"key":{"type":"string"},"value":{"type":"string"}}}},
"arrows":{"type":"array"},"cubes":{"type":"array"},
"spheres":{"type":"array","items":{"type":"object","properties":{"pose":$POSE,"size":$VEC3,"color":$COLOR}}},
"cylinders":{"type":"array"},
"lines":{"type":"array","items":{"type":"object","properties":{"type":{"type":"integer","description":"0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},"pose":$POSE,"thickness":{"type":"number"},"scale_invariant":{"type":"boolean"},"points":{"type":"array","items":$VEC3},"color":$COLOR,"colors":{"type":"array"},"indices":{"type":"array"}}}},
"triangles":{"type":"array"},
"texts":{"type":"array","items":{"type":"object","properties":{"pose":$POSE,"billboard":{"type":"boolean"},"font_size":{"type":"number"},"scale_invariant":{"type":"boolean"},"color":$COLOR,"text":{"type":"string"}}}},
"models":{"type":"array"}}}}}})json";
  const std::string log = R"json({"title":"foxglove.Log","description":"A log message","type":"object","properties":{
"timestamp":$TIME,"level":{"type":"integer","description":"0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer"}}})json";
  std::vector<McapSchemaDefinition> out;
  for (const auto& [name, text] : std::vector<std::pair<std::string, std::string>>{
           {"freewrist.JointStates", joint_states},
           {"freewrist.Tick", tick},
           {"foxglove.FrameTransforms", transforms},
           {"foxglove.SceneUpdate", scene},
           {"foxglove.Log", log}}) {
    std::string compact;
    for (char c : expand(text))
      if (c != '\n') compact.push_back(c);
    out.push_back({name, compact});
  }
  return out;
}

// ---------------------------------------------------------------- JSON text

class Json {
 public:
  explicit Json(std::string& out) : out_(out) { out_.clear(); }
  Json& raw(const char* text) {
    out_ += text;
    return *this;
  }
  Json& str(const char* text) {
    out_.push_back('"');
    for (const char* c = text; *c; ++c) {
      if (*c == '"' || *c == '\\') {
        out_.push_back('\\');
        out_.push_back(*c);
      } else if (static_cast<unsigned char>(*c) < 0x20) {
        char b[8];
        std::snprintf(b, sizeof b, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(*c)));
        out_ += b;
      } else {
        out_.push_back(*c);
      }
    }
    out_.push_back('"');
    return *this;
  }
  Json& num(double v) {
    if (!std::isfinite(v)) return raw("null");  // JSON has no NaN or infinity
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    out_ += b;
    return *this;
  }
  Json& integer(std::uint64_t v) {
    out_ += std::to_string(v);
    return *this;
  }
  Json& time(std::uint64_t ns) {
    out_ += "{\"sec\":" + std::to_string(ns / 1000000000ULL) + ",\"nsec\":" + std::to_string(ns % 1000000000ULL) + "}";
    return *this;
  }
  Json& vec3(const Eigen::Vector3d& v) {
    raw("{\"x\":").num(v.x()).raw(",\"y\":").num(v.y()).raw(",\"z\":").num(v.z());
    return raw("}");
  }
  Json& quat(const Eigen::Quaterniond& q) {
    raw("{\"x\":").num(q.x()).raw(",\"y\":").num(q.y()).raw(",\"z\":").num(q.z()).raw(",\"w\":").num(q.w());
    return raw("}");
  }
  Json& color(double r, double g, double b, double a) {
    raw("{\"r\":").num(r).raw(",\"g\":").num(g).raw(",\"b\":").num(b).raw(",\"a\":").num(a);
    return raw("}");
  }
  Json& pose(const Eigen::Vector3d& p) { return raw("{\"position\":").vec3(p).raw(",\"orientation\":{\"x\":0,\"y\":0,\"z\":0,\"w\":1}}"); }

 private:
  std::string& out_;
};

// One entity with only spheres or lines (the other arrays empty, as Foxglove expects them present).
void entity_head(Json& j, std::uint64_t t_ns, const char* id, std::uint64_t lifetime_ns) {
  j.raw("{\"timestamp\":").time(t_ns).raw(",\"frame_id\":\"base_link\",\"id\":").str(id);
  j.raw(",\"lifetime\":").time(lifetime_ns).raw(",\"frame_locked\":false,\"metadata\":[],\"arrows\":[],\"cubes\":[]");
}

void sphere(Json& j, const Eigen::Vector3d& p, double diameter, double r, double g, double b) {
  j.raw("{\"pose\":").pose(p).raw(",\"size\":").vec3(Eigen::Vector3d::Constant(diameter));
  j.raw(",\"color\":").color(r, g, b, 1.0).raw("}");
}

void line(Json& j, int type, const std::vector<Eigen::Vector3d>& points, double thickness, double r, double g,
          double b) {
  j.raw("{\"type\":").integer(static_cast<std::uint64_t>(type)).raw(",\"pose\":").pose(Eigen::Vector3d::Zero());
  j.raw(",\"thickness\":").num(thickness).raw(",\"scale_invariant\":false,\"points\":[");
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (i) j.raw(",");
    j.vec3(points[i]);
  }
  j.raw("],\"color\":").color(r, g, b, 1.0).raw(",\"colors\":[],\"indices\":[]}");
}

constexpr double kMinLateralDeviationSq = 1e-6;

}  // namespace

const std::vector<McapSchemaDefinition>& mcap_schemas() {
  static const std::vector<McapSchemaDefinition> schemas = make_schemas();
  return schemas;
}

const std::vector<std::string>& mcap_topics() {
  static const std::vector<std::string> topics = {"/joint_states", "/freewrist/tick", "/tf", "/freewrist/scene",
                                                  "/freewrist/events"};
  return topics;
}

Eigen::Vector3d instantaneous_centre(const Eigen::Matrix3d& I_J, const Eigen::Vector3d& O_W,
                                     const Eigen::Vector3d& O_axis, double probe_length_m) noexcept {
  Eigen::Matrix2d M;
  M << I_J(0, 0) - 1.0, I_J(0, 2), I_J(2, 0), I_J(2, 2) - 1.0;
  const double norm_sq = M.squaredNorm();
  if (!(norm_sq >= kMinLateralDeviationSq)) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  const double s = -probe_length_m * M.trace() / norm_sq;
  return O_W + s * O_axis.normalized();
}

RtMcapLog::RtMcapLog(const std::string& path, const ApolloModel& model, const McapScene& scene,
                     const std::string& comment, std::uint64_t start_epoch_ns)
    : writer_(std::make_unique<McapWriter>(path)),
      kinematics_(model),
      scene_(scene),
      start_epoch_ns_(start_epoch_ns) {
  const std::map<std::string, std::string> metadata = {{"comment", comment}, {"scene", scene.description}};
  for (std::size_t i = 0; i < mcap_schemas().size(); ++i) {
    const McapSchemaDefinition& s = mcap_schemas()[i];
    const std::uint16_t schema = writer_->add_schema(s.name, "jsonschema", s.json_schema);
    channels_.push_back(writer_->add_channel(schema, mcap_topics()[i], "json", metadata));
  }
  // The static scene: the rings, drawn once and kept (lifetime 0).
  if (!scene_.rings.empty()) {
    Json j(buffer_);
    j.raw("{\"deletions\":[],\"entities\":[");
    for (std::size_t r = 0; r < scene_.rings.size(); ++r) {
      const SceneRing& ring = scene_.rings[r];
      const Eigen::Vector3d n = ring.O_normal.normalized();
      const Eigen::Vector3d a = n.unitOrthogonal(), b = n.cross(a);
      std::vector<Eigen::Vector3d> points;
      for (int k = 0; k < 48; ++k) {
        const double phi = 2.0 * kPi * k / 48.0;
        points.push_back(ring.O_centre_m + ring.radius_m * (std::cos(phi) * a + std::sin(phi) * b));
      }
      if (r) j.raw(",");
      entity_head(j, start_epoch_ns_, ("ring/" + ring.name).c_str(), 0);
      j.raw(",\"spheres\":[],\"cylinders\":[],\"lines\":[");
      line(j, 1, points, 0.0015, 0.85, 0.45, 0.55);
      j.raw("],\"triangles\":[],\"texts\":[{\"pose\":").pose(ring.O_centre_m + ring.radius_m * b);
      j.raw(",\"billboard\":true,\"font_size\":12,\"scale_invariant\":true,\"color\":").color(1, 1, 1, 1);
      j.raw(",\"text\":").str(ring.name.c_str()).raw("}],\"models\":[]}");
    }
    j.raw("]}");
    writer_->write_message(channels_[3], start_epoch_ns_, buffer_);
  }
}

std::uint64_t RtMcapLog::time_ns(double t_s) const noexcept {
  const double ns = std::max(0.0, t_s) * 1e9;
  return start_epoch_ns_ + static_cast<std::uint64_t>(std::llround(ns));
}

void RtMcapLog::write(const RtLogRecord& record) {
  const TickRecord& k = record.tick;
  const std::uint64_t t = time_ns(record.t_s);
  Vector6d q;
  q << k.q_active, k.q_passive;
  {
    Json j(buffer_);
    j.raw("{\"timestamp\":").time(t).raw(",\"name\":[\"joint1\",\"joint2\",\"joint3\",\"joint4\",\"joint5\",\"joint6\"]");
    j.raw(",\"position\":[");
    for (int i = 0; i < kNumJoints; ++i) (i ? j.raw(",") : j).num(q(i));
    j.raw("],\"velocity\":[").num(k.qd_filtered(0)).raw(",").num(k.qd_filtered(1)).raw(",").num(k.qd_filtered(2));
    j.raw(",null,null,null],\"effort\":[").num(k.tau_command(0)).raw(",").num(k.tau_command(1)).raw(",");
    j.num(k.tau_command(2)).raw(",0,0,0]}");
    writer_->write_message(channels_[0], t, buffer_);
  }
  const double L = kinematics_.model().probe_length_m();
  const Eigen::Vector3d O_axis = (k.O_T - k.O_W).normalized();
  // The insertion frame is not in the record: the centre is along the probe
  // from W, at the distance the lateral J gives.
  const Eigen::Vector3d centre = instantaneous_centre(k.I_J, k.O_W, O_axis, L);
  const double condition = linalg::condition_number(k.I_J);
  {
    Json j(buffer_);
    j.raw("{\"timestamp\":").time(t).raw(",\"t_s\":").num(record.t_s).raw(",\"t_wake_s\":").num(record.t_wake_s);
    j.raw(",\"latency_us\":").num(record.latency_us).raw(",\"compute_us\":").num(record.compute_us);
    j.raw(",\"mode\":").str(to_string(k.mode)).raw(",\"fault\":").str(to_string(k.fault));
    j.raw(",\"status\":").str(to_string(k.status)).raw(",\"move\":").str(to_string(k.move));
    j.raw(",\"estimator_fallback\":").raw(k.estimator_fallback ? "true" : "false");
    j.raw(",\"O_W\":").vec3(k.O_W).raw(",\"O_T\":").vec3(k.O_T).raw(",\"O_W_setpoint\":").vec3(k.O_W_setpoint);
    j.raw(",\"O_T_setpoint\":").vec3(k.O_T_setpoint).raw(",\"O_force_at_W\":").vec3(k.O_force_at_W);
    j.raw(",\"tau_command\":[").num(k.tau_command(0)).raw(",").num(k.tau_command(1)).raw(",").num(k.tau_command(2));
    j.raw("],\"I_J\":[");
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) (r || c ? j.raw(",") : j).num(k.I_J(r, c));
    j.raw("],\"J_condition\":").num(condition).raw(",\"O_rotation_centre\":");
    if (centre.allFinite()) {
      j.vec3(centre);
    } else {
      j.raw("null");
    }
    j.raw(",\"estimator\":");
    if (record.has_estimator) {
      j.raw("{\"status\":").str(to_string(record.estimator.last_status));
      j.raw(",\"updates_applied\":").integer(record.estimator.updates_applied);
      j.raw(",\"skipped\":").integer(record.estimator.skipped).raw(",\"rejected\":").integer(record.estimator.rejected);
      j.raw(",\"innovation_m\":").num(record.estimator.last_innovation_m).raw("}");
    } else {
      j.raw("null");
    }
    j.raw("}");
    writer_->write_message(channels_[1], t, buffer_);
  }
  {
    // Each link in its parent, the URDF's tree (ApolloModel::to_urdf): the six
    // joints, then the probe (fixed to link6) and its tip.
    Json j(buffer_);
    j.raw("{\"transforms\":[");
    Eigen::Isometry3d parent = Eigen::Isometry3d::Identity();
    const auto transform = [&](const char* parent_name, const std::string& child, const Eigen::Isometry3d& relative) {
      if (child != "link1") j.raw(",");
      j.raw("{\"timestamp\":").time(t).raw(",\"parent_frame_id\":").str(parent_name);
      j.raw(",\"child_frame_id\":").str(child.c_str()).raw(",\"translation\":").vec3(relative.translation());
      j.raw(",\"rotation\":").quat(Eigen::Quaterniond(relative.linear())).raw("}");
    };
    for (int i = 1; i <= kNumJoints; ++i) {
      const Eigen::Isometry3d frame = kinematics_.frame_in_base(q, i);
      const std::string parent_name = i == 1 ? "base_link" : "link" + std::to_string(i - 1);
      transform(parent_name.c_str(), "link" + std::to_string(i), parent.inverse() * frame);
      parent = frame;
    }
    transform("link6", "probe", Eigen::Isometry3d::Identity());
    transform("probe", "probe_tip", parent.inverse() * kinematics_.frame_in_base(q, kNumJoints + 1));
    j.raw("]}");
    writer_->write_message(channels_[2], t, buffer_);
  }
  {
    // The probe, W's set-point, the tip's target and the rotation centre, each
    // replacing the previous record's (same ids); no finite centre deletes it.
    Json j(buffer_);
    j.raw("{\"deletions\":[");
    if (!centre.allFinite()) j.raw("{\"timestamp\":").time(t).raw(",\"type\":0,\"id\":\"rotation_centre\"}");
    j.raw("],\"entities\":[");
    entity_head(j, t, "probe", 0);
    j.raw(",\"spheres\":[");
    sphere(j, k.O_W, 0.012, 0.2, 0.7, 0.3);
    j.raw(",");
    sphere(j, k.O_T, 0.008, 0.9, 0.2, 0.2);
    j.raw("],\"cylinders\":[],\"lines\":[");
    line(j, 0, {k.O_W, k.O_T}, 0.006, 0.8, 0.8, 0.85);
    j.raw("],\"triangles\":[],\"texts\":[],\"models\":[]},");
    entity_head(j, t, "setpoints", 0);
    j.raw(",\"spheres\":[");
    sphere(j, k.O_W_setpoint, 0.006, 0.2, 0.9, 0.9);
    j.raw(",");
    sphere(j, k.O_T_setpoint, 0.006, 1.0, 0.8, 0.1);
    j.raw("],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}");
    if (centre.allFinite()) {
      j.raw(",");
      entity_head(j, t, "rotation_centre", 0);
      j.raw(",\"spheres\":[");
      sphere(j, centre, 0.01, 0.3, 0.4, 1.0);
      j.raw("],\"cylinders\":[],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}");
    }
    j.raw("]}");
    writer_->write_message(channels_[3], t, buffer_);
  }
  ++records_;
}

void RtMcapLog::write(const RtEvent& event) {
  const std::uint64_t t = time_ns(event.t_s);
  const std::string text = format_rt_event(event);
  const int level = event.kind == RtEventKind::kFault ? 4 : (event.kind == RtEventKind::kDeadlineMiss ||
                                                             event.kind == RtEventKind::kFallbackStarted)
                                                                ? 3
                                                                : 2;
  Json j(buffer_);
  j.raw("{\"timestamp\":").time(t).raw(",\"level\":").integer(static_cast<std::uint64_t>(level));
  j.raw(",\"message\":").str(text.c_str()).raw(",\"name\":\"freewrist\",\"file\":\"\",\"line\":0}");
  writer_->write_message(channels_[4], t, buffer_);
}

bool RtMcapLog::close() { return writer_->close(); }

}  // namespace freewrist
