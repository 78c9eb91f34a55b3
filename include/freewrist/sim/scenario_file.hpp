// Scenario files of the orifice simulator (TOML, docs/tissue.md): parsed,
// validated and built into a WristEnvironment here, in C++, so that the
// real-time runner (freewrist-rt) and Python (freewrist.scenarios) read the
// same files the same way.
//
// A scenario's geometry is written in the patient frame P, placed relative
// to the robot's nominal pose (NominalPose): its origin is the orifice
// point, frame.wrist_to_origin_m (default NominalPose::kWristToOrificeM) from
// the nominal W along the nominal probe axis, plus frame.offset_m (in P);
// y_P is the nominal probe axis (into the patient), z_P the base's up made
// orthogonal to it, x_P = y_P x z_P: the axes of the paper's insertion frame
// at the nominal pose (InsertionFrame::from_probe_axis).
//
// Every error is a ScenarioError naming the file (or a label such as
// "patient 7"), the field (a dotted path: ring[1].stiffness_n_m[0]) and the
// reason: a syntax error, a missing field, a wrong type, a value out of
// range, an unknown key, a structural rule (free space has no tissue, names
// are unique, ...), or a tissue element that refuses its values. Loading is
// configuration time: it allocates and throws.
#pragma once

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "freewrist/config_error.hpp"
#include "freewrist/model/apollo_model.hpp"
#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/tissue/tissue_environment.hpp"

namespace freewrist {

/// An invalid scenario file. In Python: freewrist.scenarios.ScenarioError.
class ScenarioError : public ConfigFileError {
 public:
  using ConfigFileError::ConfigFileError;
};

// ---------------------------------------------------------------- the file, validated
// Each struct is one table of the file with its defaults filled in; an
// optional table that is absent is an empty std::optional.

struct ScenarioCreepSpec {
  double time_constant_s = 0.0;
  double fraction = 0.0;
  double max_drift_m = std::numeric_limits<double>::infinity();
};

/// A [[ring]] or a [[point_contact]].
struct ScenarioElementSpec {
  std::string name;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  // patient frame
  Eigen::Matrix3d stiffness_n_m = Eigen::Matrix3d::Zero();  // principal axes, before principal_angle_deg
  bool stiffness_diagonal = true;                         // written as [k_x, k_y, k_z]
  double principal_angle_deg = 0.0;
  double stiffening_length_m = 0.0;
  double breathing_gain = 1.0;
  std::optional<ScenarioCreepSpec> creep;
  std::optional<std::string> source;
  // ring only
  double end_fade_m = 0.005;
  // point contact only
  std::optional<double> arc_length_m;  // none: at the tip
  double barrier_radius_m = 0.0;
  double barrier_stiffness_n_m = 0.0;
  std::string barrier = "lateral";  // "lateral" (around the canal axis) or "radial"
};

struct ScenarioSpec {
  struct Meta {
    std::string name, description;
    std::string model = "tissue";  // "tissue" or "free_space"
    std::optional<std::string> clinical_use;
  } scenario;
  struct Frame {
    std::optional<double> wrist_to_origin_m;  // none: NominalPose::kWristToOrificeM
    Eigen::Vector3d offset_m = Eigen::Vector3d::Zero();
  };
  std::optional<Frame> frame;
  /// [probe]: "moment" (default): the tissue carries the moment about W of
  /// the weight of the robot model's probe (ApolloModel::probe); "none": it does not.
  struct Probe {
    std::string weight_on_tissue = "moment";
    std::optional<std::string> source;
  };
  std::optional<Probe> probe;
  struct Solver {
    double tolerance_nm = 1e-10;
    int max_iterations = 50;
    double max_step_rad = 0.3;
  };
  std::optional<Solver> solver;
  struct Friction {
    double coulomb_n = 0.0, normal_coefficient = 0.0, stick_stiffness_n_m = 1e4;
    std::optional<std::string> source;
  };
  std::optional<Friction> friction;
  struct Breathing {
    Eigen::Vector3d amplitude_m = Eigen::Vector3d::Zero();  // patient frame, peak
    double frequency_hz = 0.0, phase_rad = 0.0;
    std::optional<std::string> source;
  };
  std::optional<Breathing> breathing;
  struct Workspace {
    double cone_half_angle_deg = 20.0, max_depth_m = 0.20, tip_mobility_radius_m = 0.0;
    std::optional<std::string> source;
  };
  std::optional<Workspace> workspace;
  std::vector<ScenarioElementSpec> rings, point_contacts;
  struct Trocar {
    Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
    double breathing_gain = 1.0;
    std::optional<std::string> source;
  };
  std::optional<Trocar> trocar;
};

/// Parses and validates scenario TOML text; `source` names it in errors.
ScenarioSpec parse_scenario(const std::string& toml_text, const std::string& source);

// ---------------------------------------------------------------- the built scenario

/// The patient frame P in the base frame: origin and R_OP (columns x_P, y_P, z_P).
struct PatientFrame {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_OP = Eigen::Matrix3d::Identity();
  Eigen::Vector3d point_to_base(const Eigen::Vector3d& P_p) const { return origin + R_OP * P_p; }
  Eigen::Vector3d vector_to_base(const Eigen::Vector3d& P_v) const { return R_OP * P_v; }
};

/// The patient frame of a robot at its nominal pose, wrist_to_origin_m from
/// the nominal W along the nominal probe axis, shifted by P_offset_m (in P).
struct NominalPlacement {
  PatientFrame frame;
  Eigen::Vector3d O_wrist = Eigen::Vector3d::Zero();  // W at the nominal pose
  Eigen::Vector3d O_axis = Eigen::Vector3d::UnitX();  // the nominal probe axis
};
NominalPlacement nominal_placement(const ApolloModel& robot,
                                   double wrist_to_origin_m = NominalPose::kWristToOrificeM,
                                   const Eigen::Vector3d& P_offset_m = Eigen::Vector3d::Zero());

struct LoadedScenario {
  std::string source;  // the file, or the label given
  ScenarioSpec spec;
  /// The environment (TissueEnvironment, or FreeSpaceEnvironment along the nominal axis).
  std::shared_ptr<WristEnvironment> environment;
  std::shared_ptr<TissueEnvironment> tissue;  // the same object, nullptr in free space
  /// The elements by name, in the order they were added: rings, point contacts, the probe weight.
  std::vector<std::pair<std::string, std::shared_ptr<TissueElement>>> elements;
  PatientFrame frame;
  Eigen::Vector3d nominal_wrist = Eigen::Vector3d::Zero();
  Eigen::Vector3d nominal_axis = Eigen::Vector3d::UnitX();
  double probe_length_m = 0.0;
  // The targeting workspace of a scenario ([workspace]) is built by
  // scenario_workspace() (sim/session_setup.hpp): sim does not know control.
};

/// Builds the environment of a validated scenario for a robot (it places the
/// patient frame and gives the probe length and gravity). A tissue element
/// refusing its values is a ScenarioError naming the element (ring[0], probe, ...).
LoadedScenario build_scenario(const ScenarioSpec& spec, const std::string& source,
                              const ApolloModel& robot = ApolloModel{});
/// parse_scenario + build_scenario.
LoadedScenario load_scenario_text(const std::string& toml_text, const std::string& source,
                                  const ApolloModel& robot = ApolloModel{});
/// Reads a file (ScenarioError "(file)" when it cannot be read) and loads it.
LoadedScenario load_scenario_file(const std::string& path, const ApolloModel& robot = ApolloModel{});

/// A path (contains '/' or ends with ".toml"; it must exist, and what it is the
/// loader judges: a directory, a device) or the name of a built-in scenario
/// looked up as <dir>/<name>.toml in search_dirs, in order.
/// ScenarioError when nothing is found (the message lists what is available).
std::string resolve_scenario_file(const std::string& name_or_path, const std::vector<std::string>& search_dirs);
/// Names of the *.toml files of a folder, sorted.
std::vector<std::string> scenario_names(const std::string& dir);

}  // namespace freewrist
