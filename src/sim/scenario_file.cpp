#include "freewrist/sim/scenario_file.hpp"
#include "freewrist/angles.hpp"

#include <algorithm>
#include <cmath>
#include <dirent.h>
#include <sys/stat.h>

#include "freewrist/kinematics/insertion_frame.hpp"
#include "freewrist/kinematics/kinematics.hpp"
#include "toml_schema.hpp"

namespace freewrist {
namespace {

using toml_schema::Num;
using toml_schema::Reader;
using toml_schema::Table;


[[noreturn]] void throw_scenario_error(const std::string& file, const std::string& field, const std::string& reason) {
  throw ScenarioError(file, field, reason);
}

// ---------------------------------------------------------------- the schema

const std::vector<std::string> kTopKeys = {"scenario", "frame",     "probe", "solver",        "friction",
                                           "breathing", "workspace", "ring",  "point_contact", "trocar"};

std::optional<ScenarioCreepSpec> read_creep(const Reader& r, const Table& element, const std::string& path) {
  const Table t = r.sub_table(element, path, "creep", false, {"time_constant_s", "fraction", "max_drift_m"});
  if (!t) return std::nullopt;
  const std::string p = Reader::join(path, "creep");
  ScenarioCreepSpec c;
  c.time_constant_s = r.value(t, p, "time_constant_s", Num::req().above(0.0));
  c.fraction = r.value(t, p, "fraction", Num::req().at_least(0.0).at_most(1.0));
  c.max_drift_m = r.value(t, p, "max_drift_m", Num::opt(std::numeric_limits<double>::infinity()).above(0.0));
  return c;
}

ScenarioElementSpec read_element(const Reader& r, const Table& node, const std::string& path, bool ring) {
  std::vector<std::string> keys = {"name",           "position_m",     "stiffness_n_m", "principal_angle_deg",
                                   "stiffening_length_m", "breathing_gain", "creep",  "source"};
  if (ring) {
    keys.push_back("end_fade_m");
  } else {
    for (const char* k : {"arc_length_m", "barrier_radius_m", "barrier_stiffness_n_m", "barrier"}) keys.push_back(k);
  }
  const Table t = r.table(node, path, keys);
  ScenarioElementSpec e;
  e.name = *r.string(t, path, "name", true);
  e.position_m = *r.vector3(t, path, "position_m", true);
  const std::string k_path = Reader::join(path, "stiffness_n_m");
  if (!t->contains("stiffness_n_m")) r.fail(k_path, "missing (required)");
  e.stiffness_n_m = r.matrix3(t->get("stiffness_n_m"), k_path, Num::req().at_least(0.0), true, true,
                              "must be [k_x, k_y, k_z] or a 3x3 list of lists, N/m", &e.stiffness_diagonal);
  e.principal_angle_deg = r.value(t, path, "principal_angle_deg", Num::opt(0.0).at_least(-360.0).at_most(360.0));
  e.stiffening_length_m = r.value(t, path, "stiffening_length_m", Num::opt(0.0).at_least(0.0));
  e.breathing_gain = r.value(t, path, "breathing_gain", Num::opt(1.0).at_least(0.0));
  e.creep = read_creep(r, t, path);
  e.source = r.string(t, path, "source", false);
  if (ring) {
    e.end_fade_m = r.value(t, path, "end_fade_m", Num::opt(0.005).above(0.0));
  } else {
    e.arc_length_m = r.number(t, path, "arc_length_m", Num::none().at_least(0.0));
    e.barrier_radius_m = r.value(t, path, "barrier_radius_m", Num::opt(0.0).at_least(0.0));
    e.barrier_stiffness_n_m = r.value(t, path, "barrier_stiffness_n_m", Num::opt(0.0).at_least(0.0));
    e.barrier = *r.string(t, path, "barrier", false, std::string("lateral"), {"lateral", "radial"});
  }
  return e;
}

ScenarioSpec read_spec(const Reader& r, const Table& root) {
  const Table top = r.table(root, "", kTopKeys);
  ScenarioSpec s;
  {
    const Table t = r.sub_table(top, "", "scenario", true, {"name", "description", "model", "clinical_use"});
    s.scenario.name = *r.string(t, "scenario", "name", true);
    s.scenario.description = *r.string(t, "scenario", "description", true);
    s.scenario.model = *r.string(t, "scenario", "model", false, std::string("tissue"), {"tissue", "free_space"});
    s.scenario.clinical_use = r.string(t, "scenario", "clinical_use", false);
  }
  if (const Table t = r.sub_table(top, "", "frame", false, {"wrist_to_origin_m", "offset_m"})) {
    ScenarioSpec::Frame f;
    f.wrist_to_origin_m = r.number(t, "frame", "wrist_to_origin_m", Num::none().above(0.0));
    f.offset_m = *r.vector3(t, "frame", "offset_m", false, Eigen::Vector3d::Zero());
    s.frame = f;
  }
  if (const auto probe = top->get_table("probe")) {
    // The probe's mass properties are the robot model's (ApolloModel::probe): one copy.
    for (const char* key : {"mass_kg", "com_from_wrist_m"})
      if (probe->contains(key))
        r.fail(std::string("probe.") + key,
               "the probe's mass properties are the robot model's (ApolloModel.probe, docs/model.md): remove this key");
  }
  if (const Table t = r.sub_table(top, "", "probe", false, {"weight_on_tissue", "source"})) {
    ScenarioSpec::Probe p;
    p.weight_on_tissue = *r.string(t, "probe", "weight_on_tissue", false, std::string("moment"), {"moment", "none"});
    p.source = r.string(t, "probe", "source", false);
    s.probe = p;
  }
  if (const Table t = r.sub_table(top, "", "solver", false, {"tolerance_nm", "max_iterations", "max_step_rad"})) {
    ScenarioSpec::Solver v;
    v.tolerance_nm = r.value(t, "solver", "tolerance_nm", Num::opt(1e-10).at_least(1e-14));
    v.max_iterations =
        static_cast<int>(r.value(t, "solver", "max_iterations", Num::opt(50).whole().at_least(1).at_most(10000)));
    v.max_step_rad = r.value(t, "solver", "max_step_rad", Num::opt(0.3).above(0.0).at_most(3.0));
    s.solver = v;
  }
  if (const Table t =
          r.sub_table(top, "", "friction", false, {"coulomb_n", "normal_coefficient", "stick_stiffness_n_m", "source"})) {
    ScenarioSpec::Friction f;
    f.coulomb_n = r.value(t, "friction", "coulomb_n", Num::req().at_least(0.0));
    f.normal_coefficient = r.value(t, "friction", "normal_coefficient", Num::opt(0.0).at_least(0.0));
    f.stick_stiffness_n_m = r.value(t, "friction", "stick_stiffness_n_m", Num::opt(1e4).above(0.0));
    f.source = r.string(t, "friction", "source", false);
    s.friction = f;
  }
  if (const Table t =
          r.sub_table(top, "", "breathing", false, {"amplitude_m", "frequency_hz", "phase_rad", "source"})) {
    ScenarioSpec::Breathing b;
    b.amplitude_m = *r.vector3(t, "breathing", "amplitude_m", true);
    b.frequency_hz = r.value(t, "breathing", "frequency_hz", Num::req().at_least(0.0));
    b.phase_rad = r.value(t, "breathing", "phase_rad", Num::opt(0.0));
    b.source = r.string(t, "breathing", "source", false);
    s.breathing = b;
  }
  if (const Table t = r.sub_table(top, "", "workspace", false,
                                  {"cone_half_angle_deg", "max_depth_m", "tip_mobility_radius_m", "source"})) {
    ScenarioSpec::Workspace w;
    w.cone_half_angle_deg = r.value(t, "workspace", "cone_half_angle_deg", Num::opt(20.0).above(0.0).at_most(89.0));
    w.max_depth_m = r.value(t, "workspace", "max_depth_m", Num::opt(0.20).above(0.0));
    w.tip_mobility_radius_m = r.value(t, "workspace", "tip_mobility_radius_m", Num::opt(0.0).at_least(0.0));
    w.source = r.string(t, "workspace", "source", false);
    s.workspace = w;
  }
  const std::vector<Table> rings = r.table_array(top, "", "ring");
  for (std::size_t i = 0; i < rings.size(); ++i)
    s.rings.push_back(read_element(r, rings[i], "ring[" + std::to_string(i) + "]", true));
  const std::vector<Table> contacts = r.table_array(top, "", "point_contact");
  for (std::size_t i = 0; i < contacts.size(); ++i)
    s.point_contacts.push_back(read_element(r, contacts[i], "point_contact[" + std::to_string(i) + "]", false));
  if (const Table t = r.sub_table(top, "", "trocar", false, {"position_m", "breathing_gain", "source"})) {
    ScenarioSpec::Trocar c;
    c.position_m = *r.vector3(t, "trocar", "position_m", true);
    c.breathing_gain = r.value(t, "trocar", "breathing_gain", Num::opt(1.0).at_least(0.0));
    c.source = r.string(t, "trocar", "source", false);
    s.trocar = c;
  }

  // Structure.
  if (s.scenario.model == "free_space") {
    for (const char* key : {"ring", "point_contact", "trocar", "probe", "friction", "breathing", "solver"})
      if (top->contains(key)) r.fail(key, "not allowed when scenario.model = 'free_space'");
  } else {
    if (s.rings.empty() && s.point_contacts.empty() && !s.trocar)
      r.fail("ring", "a tissue scenario needs at least one ring, point_contact or trocar");
    std::vector<std::string> names;
    for (const auto* kind : {&s.rings, &s.point_contacts}) {
      const std::string label = kind == &s.rings ? "ring" : "point_contact";
      for (std::size_t i = 0; i < kind->size(); ++i) {
        const std::string& name = (*kind)[i].name;
        if (std::find(names.begin(), names.end(), name) != names.end())
          r.fail(label + "[" + std::to_string(i) + "].name", "duplicate element name '" + name + "'");
        names.push_back(name);
      }
    }
    for (std::size_t i = 0; i < s.point_contacts.size(); ++i) {
      const ScenarioElementSpec& c = s.point_contacts[i];
      if (c.barrier_radius_m > 0.0 && !(c.barrier_stiffness_n_m > 0.0))
        r.fail("point_contact[" + std::to_string(i) + "].barrier_stiffness_n_m",
               "must be > 0 when barrier_radius_m > 0");
    }
  }
  return s;
}

// ---------------------------------------------------------------- building

/// Rotation of the patient frame's lateral axes by angle (x towards z) about y.
Eigen::Matrix3d principal(double angle_deg) {
  const double a = angle_deg * kPi / 180.0, c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3d R;
  R << c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c;
  return R;
}

}  // namespace

ScenarioSpec parse_scenario(const std::string& toml_text, const std::string& source) {
  const Reader reader(source, &throw_scenario_error);
  return read_spec(reader, reader.parse(toml_text));
}

NominalPlacement nominal_placement(const ApolloModel& robot, double wrist_to_origin_m, const Eigen::Vector3d& P_offset_m) {
  NominalPlacement out;
  Kinematics kinematics(robot);
  out.O_wrist = kinematics.wrist_position(NominalPose::active_joints_rad());
  out.O_axis = NominalPose::probe_axis_in_base();
  // P has the axes of the insertion frame of the nominal probe: R_OP = R_IO^T.
  out.frame.R_OP = InsertionFrame::from_probe_axis(out.O_axis).R_IO().transpose();
  out.frame.origin = out.O_wrist + wrist_to_origin_m * out.O_axis + out.frame.R_OP * P_offset_m;
  return out;
}

LoadedScenario build_scenario(const ScenarioSpec& spec, const std::string& source, const ApolloModel& robot) {
  LoadedScenario out;
  out.source = source;
  out.spec = spec;
  const double wrist_to_origin =
      spec.frame && spec.frame->wrist_to_origin_m ? *spec.frame->wrist_to_origin_m : NominalPose::kWristToOrificeM;
  const Eigen::Vector3d offset = spec.frame ? spec.frame->offset_m : Eigen::Vector3d::Zero();
  const NominalPlacement placement = nominal_placement(robot, wrist_to_origin, offset);
  out.frame = placement.frame;
  out.nominal_wrist = placement.O_wrist;
  out.nominal_axis = placement.O_axis;
  out.probe_length_m = robot.probe_length_m();
  const PatientFrame& frame = out.frame;
  const auto fail = [&](const std::string& field, const ConfigError& e) -> void {
    throw ScenarioError(source, field, e.what());
  };

  if (spec.scenario.model == "free_space") {
    out.environment = std::make_shared<FreeSpaceEnvironment>(out.nominal_axis);
    return out;
  }

  TissueEnvironmentConfig config;
  config.probe_length_m = out.probe_length_m;
  if (spec.solver) {
    config.solver.tolerance_nm = spec.solver->tolerance_nm;
    config.solver.max_iterations = spec.solver->max_iterations;
    config.solver.max_step_rad = spec.solver->max_step_rad;
  }
  if (spec.friction) {
    config.friction.coulomb_n = spec.friction->coulomb_n;
    config.friction.normal_coefficient = spec.friction->normal_coefficient;
    config.friction.stick_stiffness_n_m = spec.friction->stick_stiffness_n_m;
  }
  std::shared_ptr<TissueEnvironment> env;
  try {
    env = std::make_shared<TissueEnvironment>(config);
  } catch (const ConfigError& e) {
    fail("solver/friction", e);
  }

  const auto motion = [&](double gain) {
    AnchorMotionConfig m;
    if (!spec.breathing || gain == 0.0) return m;
    m.amplitude_m = frame.vector_to_base(spec.breathing->amplitude_m) * gain;
    m.frequency_hz = spec.breathing->frequency_hz;
    m.phase_rad = spec.breathing->phase_rad;
    return m;
  };
  const auto anchor = [&](const ScenarioElementSpec& e) {
    AnchorConfig a;
    a.rest_point_m = frame.point_to_base(e.position_m);
    if (e.creep) {
      a.creep.time_constant_s = e.creep->time_constant_s;
      a.creep.fraction = e.creep->fraction;
      a.creep.max_drift_m = e.creep->max_drift_m;
    }
    a.motion = motion(e.breathing_gain);
    return a;
  };
  const auto law = [&](const ScenarioElementSpec& e) {
    SpringLawConfig l;
    const Eigen::Matrix3d R = principal(e.principal_angle_deg);
    l.stiffness_n_m = frame.R_OP * (R * e.stiffness_n_m * R.transpose()) * frame.R_OP.transpose();
    l.stiffening_length_m = e.stiffening_length_m;
    return l;
  };

  for (std::size_t i = 0; i < spec.rings.size(); ++i) {
    const ScenarioElementSpec& e = spec.rings[i];
    try {
      RingConfig ring;
      ring.name = e.name;
      ring.anchor = anchor(e);
      ring.law = law(e);
      ring.end_fade_m = e.end_fade_m;
      out.elements.emplace_back(e.name, env->add_ring(ring));
    } catch (const ConfigError& error) {
      fail("ring[" + std::to_string(i) + "]", error);
    }
  }
  for (std::size_t i = 0; i < spec.point_contacts.size(); ++i) {
    const ScenarioElementSpec& e = spec.point_contacts[i];
    try {
      PointContactConfig contact;
      contact.name = e.name;
      contact.anchor = anchor(e);
      contact.law = law(e);
      contact.law.barrier_radius_m = e.barrier_radius_m;
      contact.law.barrier_stiffness_n_m = e.barrier_stiffness_n_m;
      contact.law.barrier_axis = e.barrier == "lateral" ? Eigen::Vector3d(frame.R_OP.col(1)) : Eigen::Vector3d::Zero();
      contact.at_tip = !e.arc_length_m;
      if (e.arc_length_m) contact.arc_length_m = *e.arc_length_m;
      out.elements.emplace_back(e.name, env->add_point_contact(contact));
    } catch (const ConfigError& error) {
      fail("point_contact[" + std::to_string(i) + "]", error);
    }
  }
  if (spec.probe && spec.probe->weight_on_tissue == "moment" && robot.probe.mass_kg > 0.0) {
    try {
      const ProbeWeightConfig weight = ProbeWeightConfig::of(robot);
      out.elements.emplace_back(weight.name, env->add_probe_weight(weight));
    } catch (const ConfigError& error) {
      fail("probe", error);
    }
  }
  if (spec.trocar) {
    try {
      TrocarConfig trocar;
      trocar.fulcrum_m = frame.point_to_base(spec.trocar->position_m);
      trocar.motion = motion(spec.trocar->breathing_gain);
      env->set_trocar(trocar);
    } catch (const ConfigError& error) {
      fail("trocar", error);
    }
  }
  out.tissue = env;
  out.environment = env;
  return out;
}

LoadedScenario load_scenario_text(const std::string& toml_text, const std::string& source, const ApolloModel& robot) {
  return build_scenario(parse_scenario(toml_text, source), source, robot);
}

LoadedScenario load_scenario_file(const std::string& path, const ApolloModel& robot) {
  return load_scenario_text(toml_schema::read_text_file(path, &throw_scenario_error, "scenario file"), path, robot);
}

namespace {

bool is_file(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

std::vector<std::string> scenario_names(const std::string& dir) {
  std::vector<std::string> names;
  if (DIR* d = ::opendir(dir.c_str())) {
    while (const dirent* entry = ::readdir(d)) {
      const std::string name = entry->d_name;
      if (ends_with(name, ".toml") && is_file(dir + "/" + name)) names.push_back(name.substr(0, name.size() - 5));
    }
    ::closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string resolve_scenario_file(const std::string& name_or_path, const std::vector<std::string>& search_dirs) {
  if (name_or_path.find('/') != std::string::npos || name_or_path.find('\\') != std::string::npos ||
      ends_with(name_or_path, ".toml")) {
    // What exists is the loader's to judge (a directory, a device: it says so).
    struct stat st {};
    if (::stat(name_or_path.c_str(), &st) != 0) throw ScenarioError(name_or_path, "(file)", "not found");
    return name_or_path;
  }
  std::vector<std::string> available;
  for (const std::string& dir : search_dirs) {
    const std::string path = dir + "/" + name_or_path + ".toml";
    if (is_file(path)) return path;
    for (const std::string& name : scenario_names(dir))
      if (std::find(available.begin(), available.end(), name) == available.end()) available.push_back(name);
  }
  std::sort(available.begin(), available.end());
  std::string list;
  for (std::size_t i = 0; i < available.size(); ++i) list += (i ? ", " : "") + available[i];
  throw ScenarioError(name_or_path + ".toml", "(file)",
                      "no built-in scenario '" + name_or_path + "' (available: " + list + ")");
}

}  // namespace freewrist
