#include "freewrist/config/controller_config_file.hpp"

#include <climits>
#include <sstream>
#include <string>
#include <vector>

#include "toml_schema.hpp"

namespace freewrist {
namespace {

using toml_schema::Num;
using toml_schema::Reader;
using toml_schema::Table;

[[noreturn]] void throw_file_error(const std::string& file, const std::string& field, const std::string& reason) {
  throw ConfigFileError(file, field, reason);
}

/// Reads the keys of one table into the members of a struct, each optional
/// (keeps the current value) unless every field is required.
class Fields {
 public:
  Fields(const Reader& reader, Table table, std::string path, bool required)
      : r_(reader), t_(std::move(table)), path_(std::move(path)), required_(required) {}

  void number(const char* key, double& member) {
    if (t_ && (t_->contains(key) || required_)) member = r_.value(t_, path_, key, required_ ? Num::req() : Num::opt(member));
    else if (!t_ && required_) r_.fail(Reader::join(path_, key), "missing (required)");
  }
  void integer(const char* key, int& member) {
    const Num spec = (required_ ? Num::req() : Num::opt(member)).whole().at_least(INT_MIN).at_most(INT_MAX);
    if (t_ && (t_->contains(key) || required_)) member = static_cast<int>(r_.value(t_, path_, key, spec));
    else if (!t_ && required_) r_.fail(Reader::join(path_, key), "missing (required)");
  }
  void vector3(const char* key, Eigen::Vector3d& member) {
    if (t_ && (t_->contains(key) || required_)) member = *r_.vector3(t_, path_, key, required_, member);
    else if (!t_ && required_) r_.fail(Reader::join(path_, key), "missing (required)");
  }
  void boolean(const char* key, bool& member) {
    if (t_ && (t_->contains(key) || required_)) member = *r_.boolean(t_, path_, key, required_, member);
    else if (!t_ && required_) r_.fail(Reader::join(path_, key), "missing (required)");
  }
  /// An enum by its name in table (named_enum.hpp), e.g. open_loop_model = "rigid_probe".
  template <class Enum, std::size_t N>
  void choice(const char* key, Enum& member, const NamedValue<Enum> (&table)[N]) {
    std::vector<std::string> names;
    for (const auto& entry : table) names.emplace_back(entry.name);
    if (t_ && (t_->contains(key) || required_)) {
      const std::string name = *r_.string(t_, path_, key, required_, std::string(name_in(table, member)), names);
      for (const auto& entry : table)
        if (name == entry.name) member = entry.value;
    } else if (!t_ && required_) {
      r_.fail(Reader::join(path_, key), "missing (required)");
    }
  }
  void matrix3(const char* key, Eigen::Matrix3d& member) {
    const std::string field = Reader::join(path_, key);
    if (!t_ || !t_->contains(key)) {
      if (required_) r_.fail(field, "missing (required)");
      return;
    }
    member = r_.matrix3(t_->get(key), field, Num::req(), false, false,
                        "must be [j_xx, j_yy, j_zz] (a diagonal) or a 3x3 list of lists", nullptr);
  }

 private:
  const Reader& r_;
  Table t_;
  std::string path_;
  bool required_;
};

void read_gains(const Reader& r, const Table& parent, const std::string& path, const std::string& key,
                WristImpedanceGains& g, bool required) {
  const std::string p = Reader::join(path, key);
  Fields f(r,
           r.sub_table(parent, path, key, required,
                       {"stiffness_n_m", "integral_gain_n_m_s", "damping_n_s_m", "integral_force_limit_n"}),
           p, required);
  f.number("stiffness_n_m", g.stiffness_n_m);
  f.number("integral_gain_n_m_s", g.integral_gain_n_m_s);
  f.number("damping_n_s_m", g.damping_n_s_m);
  f.number("integral_force_limit_n", g.integral_force_limit_n);
}

void read_limits(const Reader& r, const Table& parent, const std::string& path, const std::string& key,
                 SetpointLimits& l, bool required) {
  Fields f(r, r.sub_table(parent, path, key, required, {"max_speed_m_s", "max_acceleration_m_s2"}),
           Reader::join(path, key), required);
  f.number("max_speed_m_s", l.max_speed_m_s);
  f.number("max_acceleration_m_s2", l.max_acceleration_m_s2);
}

ControllerConfig read_config(const Reader& r, const Table& root, bool all) {
  ControllerConfig c;
  const Table top = r.table(root, "",
                            {"period_s", "free_damping_n_s_m", "velocity_filter_cutoff_hz", "torque_rate_limit_nm_s",
                             "torque_limit_scale", "flight_recorder_ticks", "impedance", "adjustment", "targeting",
                             "watchdog", "monitor"});
  Fields f(r, top, "", all);
  f.number("period_s", c.period_s);
  f.number("free_damping_n_s_m", c.free_damping_n_s_m);
  f.number("velocity_filter_cutoff_hz", c.velocity_filter_cutoff_hz);
  f.vector3("torque_rate_limit_nm_s", c.torque_rate_limit_nm_s);
  f.number("torque_limit_scale", c.torque_limit_scale);
  f.integer("flight_recorder_ticks", c.flight_recorder_ticks);
  read_gains(r, top, "", "impedance", c.impedance, all);
  read_limits(r, top, "", "adjustment", c.adjustment, all);
  {
    const Table t = r.sub_table(top, "", "targeting", all,
                                {"closed_loop", "tip_setpoint", "identification", "dwell_s", "max_wrist_step_m",
                                 "max_wrist_travel_m", "open_loop_model", "tissue_feedforward", "min_singular_value",
                                 "closed_loop_singular_value_ratio", "estimator_decimation", "estimator_stale_periods",
                                 "fallback_J"});
    TargetingConfig& tc = c.targeting;
    Fields g(r, t, "targeting", all);
    g.number("dwell_s", tc.dwell_s);
    g.number("max_wrist_step_m", tc.max_wrist_step_m);
    g.number("max_wrist_travel_m", tc.max_wrist_travel_m);
    g.choice("open_loop_model", tc.open_loop_model, kOpenLoopModelNames);
    g.boolean("tissue_feedforward", tc.tissue_feedforward);
    g.number("min_singular_value", tc.min_singular_value);
    g.number("closed_loop_singular_value_ratio", tc.closed_loop_singular_value_ratio);
    g.integer("estimator_decimation", tc.estimator_decimation);
    g.integer("estimator_stale_periods", tc.estimator_stale_periods);
    g.matrix3("fallback_J", tc.fallback_J);
    if (t) {
      read_gains(r, t, "targeting", "closed_loop", tc.closed_loop, all);
      read_limits(r, t, "targeting", "tip_setpoint", tc.tip_setpoint, all);
      IdentificationConfig& id = tc.identification;
      Fields h(r, r.sub_table(t, "targeting", "identification", all, {"enabled", "amplitude_m", "max_speed_m_s", "cycles"}),
               "targeting.identification", all);
      h.boolean("enabled", id.enabled);
      h.number("amplitude_m", id.amplitude_m);
      h.number("max_speed_m_s", id.max_speed_m_s);
      h.integer("cycles", id.cycles);
    }
  }
  {
    Fields g(r,
             r.sub_table(top, "", "watchdog", all,
                         {"max_tick_interval_periods", "overrun_tolerance", "max_consecutive_overruns"}),
             "watchdog", all);
    g.number("max_tick_interval_periods", c.watchdog.max_tick_interval_periods);
    g.number("overrun_tolerance", c.watchdog.overrun_tolerance);
    g.integer("max_consecutive_overruns", c.watchdog.max_consecutive_overruns);
  }
  {
    MonitorConfig& m = c.monitor;
    Fields g(r,
             r.sub_table(top, "", "monitor", all,
                         {"encoder_jump_margin_rad", "following_error_limit_m", "velocity_limit_scale",
                          "velocity_mismatch_limit_rad_s", "velocity_mismatch_ticks", "brake_engage_timeout_ticks",
                          "brake_wait_damping_nm_s_rad"}),
             "monitor", all);
    g.number("encoder_jump_margin_rad", m.encoder_jump_margin_rad);
    g.number("following_error_limit_m", m.following_error_limit_m);
    g.number("velocity_limit_scale", m.velocity_limit_scale);
    g.number("velocity_mismatch_limit_rad_s", m.velocity_mismatch_limit_rad_s);
    g.integer("velocity_mismatch_ticks", m.velocity_mismatch_ticks);
    g.integer("brake_engage_timeout_ticks", m.brake_engage_timeout_ticks);
    g.number("brake_wait_damping_nm_s_rad", m.brake_wait_damping_nm_s_rad);
  }
  // The ranges: ControllerConfig::validate(), its field named in the file's terms.
  try {
    c.validate();
  } catch (const ConfigError& e) {
    const std::string message = e.what();
    const std::string prefix = "ControllerConfig.";
    const std::size_t colon = message.find(": ");
    if (message.compare(0, prefix.size(), prefix) == 0 && colon != std::string::npos)
      r.fail(message.substr(prefix.size(), colon - prefix.size()), message.substr(colon + 2));
    r.fail("(values)", message);
  }
  return c;
}

std::string f(double v) { return toml_schema::format_float(v); }

std::string vec(const Eigen::Vector3d& v) { return "[" + f(v(0)) + ", " + f(v(1)) + ", " + f(v(2)) + "]"; }

}  // namespace

ControllerConfig parse_controller_config(const std::string& toml_text, const std::string& source,
                                         bool require_every_field) {
  const Reader reader(source, &throw_file_error);
  return read_config(reader, reader.parse(toml_text), require_every_field);
}

ControllerConfig load_controller_config(const std::string& path, bool require_every_field) {
  return parse_controller_config(toml_schema::read_text_file(path, &throw_file_error, "gains file"), path,
                                 require_every_field);
}

std::string controller_config_to_toml(const ControllerConfig& c) {
  std::ostringstream os;
  const auto gains = [&](const char* table, const WristImpedanceGains& g) {
    os << "\n[" << table << "]\nstiffness_n_m = " << f(g.stiffness_n_m)
       << "\nintegral_gain_n_m_s = " << f(g.integral_gain_n_m_s) << "\ndamping_n_s_m = " << f(g.damping_n_s_m)
       << "\nintegral_force_limit_n = " << f(g.integral_force_limit_n) << "\n";
  };
  const auto limits = [&](const char* table, const SetpointLimits& l) {
    os << "\n[" << table << "]\nmax_speed_m_s = " << f(l.max_speed_m_s)
       << "\nmax_acceleration_m_s2 = " << f(l.max_acceleration_m_s2) << "\n";
  };
  os << "period_s = " << f(c.period_s) << "\nfree_damping_n_s_m = " << f(c.free_damping_n_s_m)
     << "\nvelocity_filter_cutoff_hz = " << f(c.velocity_filter_cutoff_hz)
     << "\ntorque_rate_limit_nm_s = " << vec(c.torque_rate_limit_nm_s)
     << "\ntorque_limit_scale = " << f(c.torque_limit_scale) << "\nflight_recorder_ticks = " << c.flight_recorder_ticks
     << "\n";
  gains("impedance", c.impedance);
  limits("adjustment", c.adjustment);
  const TargetingConfig& t = c.targeting;
  os << "\n[targeting]\ndwell_s = " << f(t.dwell_s) << "\nmax_wrist_step_m = " << f(t.max_wrist_step_m)
     << "\nmax_wrist_travel_m = " << f(t.max_wrist_travel_m) << "\nopen_loop_model = \"" << to_string(t.open_loop_model)
     << "\"\ntissue_feedforward = " << (t.tissue_feedforward ? "true" : "false")
     << "\nmin_singular_value = " << f(t.min_singular_value)
     << "\nclosed_loop_singular_value_ratio = " << f(t.closed_loop_singular_value_ratio)
     << "\nestimator_decimation = " << t.estimator_decimation
     << "\nestimator_stale_periods = " << t.estimator_stale_periods << "\nfallback_J = [";
  for (int i = 0; i < 3; ++i) os << (i ? ", " : "") << vec(t.fallback_J.row(i).transpose());
  os << "]\n";
  gains("targeting.closed_loop", t.closed_loop);
  limits("targeting.tip_setpoint", t.tip_setpoint);
  const IdentificationConfig& id = t.identification;
  os << "\n[targeting.identification]\nenabled = " << (id.enabled ? "true" : "false")
     << "\namplitude_m = " << f(id.amplitude_m) << "\nmax_speed_m_s = " << f(id.max_speed_m_s)
     << "\ncycles = " << id.cycles << "\n";
  os << "\n[watchdog]\nmax_tick_interval_periods = " << f(c.watchdog.max_tick_interval_periods)
     << "\noverrun_tolerance = " << f(c.watchdog.overrun_tolerance)
     << "\nmax_consecutive_overruns = " << c.watchdog.max_consecutive_overruns << "\n";
  const MonitorConfig& m = c.monitor;
  os << "\n[monitor]\nencoder_jump_margin_rad = " << f(m.encoder_jump_margin_rad)
     << "\nfollowing_error_limit_m = " << f(m.following_error_limit_m)
     << "\nvelocity_limit_scale = " << f(m.velocity_limit_scale)
     << "\nvelocity_mismatch_limit_rad_s = " << f(m.velocity_mismatch_limit_rad_s)
     << "\nvelocity_mismatch_ticks = " << m.velocity_mismatch_ticks
     << "\nbrake_engage_timeout_ticks = " << m.brake_engage_timeout_ticks
     << "\nbrake_wait_damping_nm_s_rad = " << f(m.brake_wait_damping_nm_s_rad) << "\n";
  return os.str();
}

}  // namespace freewrist
