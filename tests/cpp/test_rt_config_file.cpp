// The gains file: the shipped config/controller.toml holds every field with
// its default, any configuration round-trips through TOML, and bad files are
// rejected naming the file, the field and the reason.
#include <gtest/gtest.h>

#include <string>

#include "freewrist/config/controller_config_file.hpp"

#ifndef FREEWRIST_SOURCE_DIR
#error "the test needs FREEWRIST_SOURCE_DIR (tests/cpp/CMakeLists.txt)"
#endif

namespace freewrist {
namespace {

const std::string kShipped = std::string(FREEWRIST_SOURCE_DIR) + "/config/controller.toml";

TEST(ControllerConfigFile, TheShippedFileHoldsEveryFieldWithItsDefault) {
  const ControllerConfig c = load_controller_config(kShipped, /*require_every_field=*/true);
  EXPECT_EQ(controller_config_to_toml(c), controller_config_to_toml(ControllerConfig{}));
}

TEST(ControllerConfigFile, EveryFieldRoundTrips) {
  ControllerConfig c;
  c.period_s = 0.002;
  c.impedance.stiffness_n_m = 250.5;
  c.free_damping_n_s_m = 1.25;
  c.velocity_filter_cutoff_hz = 40.0;
  c.torque_rate_limit_nm_s = Eigen::Vector3d(100.0, 200.0, 300.0);
  c.torque_limit_scale = 0.9;
  c.adjustment.max_speed_m_s = 0.01;
  c.targeting.closed_loop.damping_n_s_m = 33.0;
  c.targeting.tip_setpoint.max_acceleration_m_s2 = 0.015;
  c.targeting.dwell_s = 0.3;
  c.targeting.estimator_decimation = 5;
  c.targeting.estimator_stale_periods = 7;
  c.targeting.fallback_J << -1.2, 0.01, 0.0, 0.0, 1.0, 0.0, 0.02, 0.0, -1.3;
  c.watchdog.max_tick_interval_periods = 10.0;
  c.watchdog.max_consecutive_overruns = 50;
  c.monitor.following_error_limit_m = 0.05;
  c.monitor.velocity_mismatch_ticks = 40;
  c.flight_recorder_ticks = 500;
  const std::string text = controller_config_to_toml(c);
  const ControllerConfig back = parse_controller_config(text, "round trip", true);
  EXPECT_EQ(controller_config_to_toml(back), text);
  EXPECT_EQ(back.targeting.fallback_J, c.targeting.fallback_J);
  EXPECT_EQ(back.torque_rate_limit_nm_s, c.torque_rate_limit_nm_s);
}

TEST(ControllerConfigFile, MissingKeysKeepTheirDefaults) {
  const ControllerConfig c = parse_controller_config("[impedance]\nstiffness_n_m = 200.0\n", "partial");
  EXPECT_DOUBLE_EQ(c.impedance.stiffness_n_m, 200.0);
  EXPECT_DOUBLE_EQ(c.impedance.damping_n_s_m, ControllerConfig{}.impedance.damping_n_s_m);
  EXPECT_DOUBLE_EQ(c.period_s, 1e-3);
  const ControllerConfig diagonal = parse_controller_config("[targeting]\nfallback_J = [-1.0, 1.0, -2.0]\n", "d");
  EXPECT_EQ(diagonal.targeting.fallback_J, Eigen::Vector3d(-1.0, 1.0, -2.0).asDiagonal().toDenseMatrix());
  EXPECT_THROW(parse_controller_config("[impedance]\nstiffness_n_m = 200.0\n", "partial", true), ConfigFileError);
}

struct Bad {
  const char* text;
  const char* field;
  const char* reason;
};

TEST(ControllerConfigFile, BadFilesNameTheFileTheFieldAndTheReason) {
  const Bad cases[] = {
      {"peroid_s = 0.001\n", "peroid_s", "unknown key (allowed here: period_s,"},
      {"[impedance]\nstifness_n_m = 1.0\n", "impedance.stifness_n_m", "unknown key"},
      {"[targeting.closed_loop]\nk = 1.0\n", "targeting.closed_loop.k", "unknown key"},
      {"period_s = \"fast\"\n", "period_s", "must be a number (got 'fast')"},
      {"[watchdog]\nmax_consecutive_overruns = 2.5\n", "watchdog.max_consecutive_overruns", "must be an integer"},
      {"torque_rate_limit_nm_s = [1.0, 2.0]\n", "torque_rate_limit_nm_s", "must be a list of 3 numbers"},
      {"[targeting]\nfallback_J = 3.0\n", "targeting.fallback_J", "must be [j_xx, j_yy, j_zz]"},
      {"impedance = 3.0\n", "impedance", "must be a table"},
      // ranges: ControllerConfig::validate, named in the file's terms
      {"period_s = 0.5\n", "period_s", "must be in (0, 0.01] s"},
      {"[impedance]\nstiffness_n_m = -1.0\n", "impedance.stiffness_n_m", "must be finite and >= 0"},
      {"[watchdog]\nmax_tick_interval_periods = 0.5\n", "watchdog.max_tick_interval_periods", ""},
      {"[monitor]\nbrake_engage_timeout_ticks = 0\n", "monitor.brake_engage_timeout_ticks", "must be >= 1"},
      {"period_s = \n", "(syntax)", ""},
  };
  for (const Bad& c : cases) {
    try {
      parse_controller_config(c.text, "gains.toml");
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const ConfigFileError& e) {
      EXPECT_EQ(e.file(), "gains.toml");
      EXPECT_EQ(e.field(), c.field) << e.what();
      EXPECT_NE(e.reason().find(c.reason), std::string::npos) << e.what();
    }
  }
  try {
    load_controller_config("/nonexistent/gains.toml");
    ADD_FAILURE();
  } catch (const ConfigFileError& e) {
    EXPECT_EQ(e.field(), "(file)");
    EXPECT_EQ(e.reason(), "not found");
  }
}

}  // namespace
}  // namespace freewrist
