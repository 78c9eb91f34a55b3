// Configuration files, read in C++ for Python and freewrist-rt alike: the
// scenario files of the orifice simulator (sim/scenario_file.hpp, used by
// freewrist.scenarios) and the gains file (config/controller_config_file.hpp).
// Their errors are freewrist.ConfigFileError(file, field, reason) and its
// subclass freewrist.scenarios.ScenarioError, both ValueErrors.
#include <cmath>
#include <string>
#include <vector>

#include <pybind11/eval.h>
#include <pybind11/stl.h>

#include "common.hpp"
#include "freewrist/config/controller_config_file.hpp"
#include "freewrist/config/toml_text.hpp"
#include "freewrist/sim/session_setup.hpp"
#include "freewrist/sim/scenario_file.hpp"

namespace freewrist {
namespace bindings {
namespace {

// The Python classes of the two errors (set once at import, never freed).
py::handle g_file_error;
py::handle g_scenario_error;

const char* kErrorClasses = R"(
class ConfigFileError(ConfigError):
    """An invalid configuration file: ``file``, ``field`` and ``reason`` say why (a ValueError).

    ``field`` is a dotted path such as ``ring[1].stiffness_n_m[0]``, or
    ``(file)`` (cannot be read) / ``(syntax)`` (not TOML).
    """

    def __init__(self, file, field, reason):
        self.file = str(file)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.file}: {field}: {reason}")

    def __reduce__(self):
        return (type(self), (self.file, self.field, self.reason))


class ScenarioError(ConfigFileError):
    """A scenario file is invalid. ``file``, ``field`` and ``reason`` say why."""
)";

// A file's name, a field or a reason can quote bytes that are not UTF-8 (a
// file's own, a path's): decoded with backslash escapes, the error stays a
// ConfigFileError (a strict decode would raise UnicodeDecodeError instead).
py::object lenient_str(const std::string& s) {
  return py::reinterpret_steal<py::object>(
      PyUnicode_DecodeUTF8(s.data(), static_cast<Py_ssize_t>(s.size()), "backslashreplace"));
}

void raise_file_error(py::handle cls, const ConfigFileError& e) {
  const py::object error =
      py::reinterpret_borrow<py::object>(cls)(lenient_str(e.file()), lenient_str(e.field()), lenient_str(e.reason()));
  PyErr_SetObject(cls.ptr(), error.ptr());
}

py::object optional_string(const std::optional<std::string>& s) { return s ? py::object(py::str(*s)) : py::none(); }
py::object optional_number(const std::optional<double>& v) { return v ? py::object(py::float_(*v)) : py::none(); }
py::list list3(const Eigen::Vector3d& v) { return py::cast(std::vector<double>{v(0), v(1), v(2)}); }

py::object element_dict(const ScenarioElementSpec& e, bool ring) {
  py::dict d;
  d["name"] = e.name;
  d["position_m"] = list3(e.position_m);
  if (e.stiffness_diagonal) {
    d["stiffness_n_m"] = list3(e.stiffness_n_m.diagonal());
  } else {
    py::list rows;
    for (int i = 0; i < 3; ++i) rows.append(list3(e.stiffness_n_m.row(i).transpose()));
    d["stiffness_n_m"] = rows;
  }
  d["principal_angle_deg"] = e.principal_angle_deg;
  d["stiffening_length_m"] = e.stiffening_length_m;
  d["breathing_gain"] = e.breathing_gain;
  if (e.creep) {
    py::dict c;
    c["time_constant_s"] = e.creep->time_constant_s;
    c["fraction"] = e.creep->fraction;
    c["max_drift_m"] = e.creep->max_drift_m;
    d["creep"] = c;
  } else {
    d["creep"] = py::none();
  }
  d["source"] = optional_string(e.source);
  if (ring) {
    d["end_fade_m"] = e.end_fade_m;
  } else {
    d["arc_length_m"] = optional_number(e.arc_length_m);
    d["barrier_radius_m"] = e.barrier_radius_m;
    d["barrier_stiffness_n_m"] = e.barrier_stiffness_n_m;
    d["barrier"] = e.barrier;
  }
  return d;
}

/// The validated file as a dict, defaults filled in, None for what is absent
/// (what freewrist.scenarios.Scenario.data holds).
py::dict spec_dict(const ScenarioSpec& s) {
  py::dict d;
  py::dict meta;
  meta["name"] = s.scenario.name;
  meta["description"] = s.scenario.description;
  meta["model"] = s.scenario.model;
  meta["clinical_use"] = optional_string(s.scenario.clinical_use);
  d["scenario"] = meta;
  if (s.frame) {
    py::dict f;
    f["wrist_to_origin_m"] = optional_number(s.frame->wrist_to_origin_m);
    f["offset_m"] = list3(s.frame->offset_m);
    d["frame"] = f;
  } else {
    d["frame"] = py::none();
  }
  if (s.probe) {
    py::dict p;
    p["weight_on_tissue"] = s.probe->weight_on_tissue;
    p["source"] = optional_string(s.probe->source);
    d["probe"] = p;
  } else {
    d["probe"] = py::none();
  }
  if (s.solver) {
    py::dict v;
    v["tolerance_nm"] = s.solver->tolerance_nm;
    v["max_iterations"] = s.solver->max_iterations;
    v["max_step_rad"] = s.solver->max_step_rad;
    d["solver"] = v;
  } else {
    d["solver"] = py::none();
  }
  if (s.friction) {
    py::dict f;
    f["coulomb_n"] = s.friction->coulomb_n;
    f["normal_coefficient"] = s.friction->normal_coefficient;
    f["stick_stiffness_n_m"] = s.friction->stick_stiffness_n_m;
    f["source"] = optional_string(s.friction->source);
    d["friction"] = f;
  } else {
    d["friction"] = py::none();
  }
  if (s.breathing) {
    py::dict b;
    b["amplitude_m"] = list3(s.breathing->amplitude_m);
    b["frequency_hz"] = s.breathing->frequency_hz;
    b["phase_rad"] = s.breathing->phase_rad;
    b["source"] = optional_string(s.breathing->source);
    d["breathing"] = b;
  } else {
    d["breathing"] = py::none();
  }
  if (s.workspace) {
    py::dict w;
    w["cone_half_angle_deg"] = s.workspace->cone_half_angle_deg;
    w["max_depth_m"] = s.workspace->max_depth_m;
    w["tip_mobility_radius_m"] = s.workspace->tip_mobility_radius_m;
    w["source"] = optional_string(s.workspace->source);
    d["workspace"] = w;
  } else {
    d["workspace"] = py::none();
  }
  py::list rings, contacts;
  for (const ScenarioElementSpec& e : s.rings) rings.append(element_dict(e, true));
  for (const ScenarioElementSpec& e : s.point_contacts) contacts.append(element_dict(e, false));
  d["ring"] = rings;
  d["point_contact"] = contacts;
  if (s.trocar) {
    py::dict t;
    t["position_m"] = list3(s.trocar->position_m);
    t["breathing_gain"] = s.trocar->breathing_gain;
    t["source"] = optional_string(s.trocar->source);
    d["trocar"] = t;
  } else {
    d["trocar"] = py::none();
  }
  return d;
}

/// A loaded scenario as the dict freewrist.scenarios builds its Scenario from.
py::dict scenario_dict(const LoadedScenario& s) {
  py::dict d;
  d["source"] = s.source;
  d["name"] = s.spec.scenario.name;
  d["description"] = s.spec.scenario.description;
  d["model"] = s.spec.scenario.model;
  d["environment"] = py::cast(s.environment);
  py::list elements;
  for (const auto& [name, element] : s.elements) elements.append(py::make_tuple(name, py::cast(element)));
  d["elements"] = elements;
  d["frame_origin"] = Eigen::Vector3d(s.frame.origin);
  d["R_OP"] = Eigen::Matrix3d(s.frame.R_OP);
  d["nominal_wrist"] = Eigen::Vector3d(s.nominal_wrist);
  d["nominal_axis"] = Eigen::Vector3d(s.nominal_axis);
  d["probe_length"] = s.probe_length_m;
  d["data"] = spec_dict(s.spec);
  d["workspace"] = scenario_workspace(s);
  return d;
}

}  // namespace

void bind_config(py::module_& m) {
  py::dict ns;
  ns["__name__"] = "freewrist._core";
  ns["ConfigError"] = m.attr("ConfigError");
  py::exec(kErrorClasses, ns);
  m.attr("ConfigFileError") = ns["ConfigFileError"];
  m.attr("ScenarioError") = ns["ScenarioError"];
  g_file_error = py::object(ns["ConfigFileError"]).inc_ref();
  g_scenario_error = py::object(ns["ScenarioError"]).inc_ref();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ScenarioError& e) {
      raise_file_error(g_scenario_error, e);
    } catch (const ConfigFileError& e) {
      raise_file_error(g_file_error, e);
    }
  });

  // ---------------------------------------------------------------- scenarios
  m.def(
      "load_scenario_file",
      [](const std::string& path, const ApolloModel& model) { return scenario_dict(load_scenario_file(path, model)); },
      py::arg("path"), py::arg("model") = ApolloModel(), R"doc(
Read, validate and build a scenario file (TOML) for a robot model, in C++.
Returns a dict: source, name, description, model, environment, elements
[(name, element)], frame_origin, R_OP, nominal_wrist, nominal_axis,
probe_length, data (the validated file, defaults filled in, None where
absent) and workspace (TargetingWorkspace). freewrist.scenarios.load() wraps
it. Raises ScenarioError(file, field, reason).)doc");
  m.def(
      "load_scenario_text",
      [](const std::string& text, const std::string& source, const ApolloModel& model) {
        return scenario_dict(load_scenario_text(text, source, model));
      },
      py::arg("text"), py::arg("source"), py::arg("model") = ApolloModel(),
      "As load_scenario_file, from TOML text; `source` names it in errors (a file or a label).");
  m.def("resolve_scenario_file", &resolve_scenario_file, py::arg("name_or_path"), py::arg("search_dirs"),
        "A path (with '/' or ending in .toml; it must exist) or a built-in name looked up as <dir>/<name>.toml. "
        "Raises ScenarioError.");
  m.def("scenario_names", &scenario_names, py::arg("dir"), "Names of the *.toml files of a folder, sorted.");

  // ---------------------------------------------------------------- TOML text's bounds
  m.attr("MAX_TOML_NESTING") = kMaxTomlNesting;
  m.attr("MAX_TOML_KEY_PARTS") = kMaxTomlKeyParts;
  m.def("read_toml_file", &read_toml_file, py::arg("path"), py::arg("what") = "TOML file",
        "The text of a TOML file read as the C++ loaders read theirs: bounded (a regular file of at most 1 MiB, "
        "a path without NUL), UTF-8, nesting at most MAX_TOML_NESTING deep and dotted keys of at most "
        "MAX_TOML_KEY_PARTS parts. Raises ConfigFileError(file, field, reason), field '(file)' or '(syntax)'.");
  m.def("check_toml_text", &check_toml_text, py::arg("text"), py::arg("source") = "<string>",
        "check_toml_text's bounds on TOML text (read_toml_file's, for a text): raises ConfigFileError(source, "
        "'(syntax)', reason) naming the line and column.");

  // ---------------------------------------------------------------- the gains file
  const auto load = [](const std::string& path, bool require_every_field) {
    return load_controller_config(path, require_every_field);
  };
  const char* load_doc =
      "Read a gains file (TOML, every ControllerConfig field, see config/controller.toml; a missing key keeps "
      "its default unless require_every_field). Raises ConfigFileError(file, field, reason).";
  m.def("load_controller_config", load, py::arg("path"), py::arg("require_every_field") = false, load_doc);
  py::object cls = m.attr("ControllerConfig");
  cls.attr("from_file") = py::staticmethod(
      py::cpp_function(load, py::name("from_file"), py::arg("path"), py::arg("require_every_field") = false, load_doc));
  cls.attr("from_toml") = py::staticmethod(py::cpp_function(
      [](const std::string& text, const std::string& source, bool require_every_field) {
        return parse_controller_config(text, source, require_every_field);
      },
      py::name("from_toml"), py::arg("text"), py::arg("source") = "<string>", py::arg("require_every_field") = false,
      "The same from TOML text; source names it in errors."));
  cls.attr("to_toml") = py::cpp_function([](const ControllerConfig& c) { return controller_config_to_toml(c); },
                                         py::name("to_toml"), py::is_method(cls),
                                         "Every field as TOML (from_toml reads it back exactly).");
}

}  // namespace bindings
}  // namespace freewrist
