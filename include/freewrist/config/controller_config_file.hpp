// The gains file: every field of ControllerConfig in TOML (config/controller.toml
// is the documented default), read by the real-time runner and by Python
// (freewrist.ControllerConfig.from_file / freewrist.load_controller_config).
//
// Keys are the C++ member names, tables the nested structs:
//   period_s, free_damping_n_s_m, velocity_filter_cutoff_hz,
//   torque_rate_limit_nm_s = [a, b, c], torque_limit_scale, flight_recorder_ticks,
//   [impedance], [adjustment], [targeting] (fallback_J = [d1, d2, d3] or a 3x3),
//   [targeting.closed_loop], [targeting.tip_setpoint], [targeting.identification],
//   [watchdog], [monitor]; enums by name (open_loop_model = "rigid_probe").
// A missing key keeps its ControllerConfig{} default (unless every field is
// required). The file is checked for unknown keys and types here, then the
// values by ControllerConfig::validate() (the one place the ranges live).
// Errors are ConfigFileError naming the file, the field (impedance.stiffness_n_m)
// and the reason. Configuration time: allocates and throws.
#pragma once

#include <string>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/config_error.hpp"

namespace freewrist {

/// Parses gains from TOML text; source names it in errors. With
/// require_every_field, a missing key is an error too (the shipped file has them all).
ControllerConfig parse_controller_config(const std::string& toml_text, const std::string& source,
                                         bool require_every_field = false);
/// Reads a gains file ((file) "not found" / "cannot be read" when it cannot be read).
ControllerConfig load_controller_config(const std::string& path, bool require_every_field = false);
/// Every field of a configuration as TOML that parse_controller_config() reads back exactly.
std::string controller_config_to_toml(const ControllerConfig& config);

}  // namespace freewrist
