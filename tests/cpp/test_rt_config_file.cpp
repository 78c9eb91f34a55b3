// The gains file: the shipped config/controller.toml holds every field with
// its default, any configuration round-trips through TOML, and bad files are
// rejected naming the file, the field and the reason; what is not a gains file
// at all (a directory, a device, a FIFO, deep nesting, bytes that are not
// UTF-8, a path with a NUL) is refused before it is parsed.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "freewrist/bounded_read.hpp"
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
  c.targeting.max_wrist_travel_m = 0.045;
  c.targeting.closed_loop_singular_value_ratio = 0.65;
  c.targeting.open_loop_model = OpenLoopModel::kLinear;
  c.targeting.tissue_feedforward = false;
  c.targeting.identification.enabled = false;
  c.targeting.identification.amplitude_m = 1.5e-3;
  c.targeting.identification.max_speed_m_s = 0.01;
  c.targeting.identification.cycles = 3;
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
  EXPECT_EQ(back.targeting.open_loop_model, OpenLoopModel::kLinear);
  EXPECT_FALSE(back.targeting.tissue_feedforward);
  EXPECT_FALSE(back.targeting.identification.enabled);
  EXPECT_DOUBLE_EQ(back.targeting.max_wrist_travel_m, 0.045);
  EXPECT_DOUBLE_EQ(back.targeting.closed_loop_singular_value_ratio, 0.65);
  EXPECT_DOUBLE_EQ(back.targeting.identification.amplitude_m, 1.5e-3);
  EXPECT_EQ(back.targeting.identification.cycles, 3);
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
      {"[targeting]\nopen_loop_model = \"rigid\"\n", "targeting.open_loop_model", "must be one of 'linear', 'rigid_probe'"},
      {"[targeting]\ntissue_feedforward = 1\n", "targeting.tissue_feedforward", "must be true or false"},
      {"[targeting.identification]\nenabled = \"yes\"\n", "targeting.identification.enabled", "must be true or false"},
      {"[targeting.identification]\nperiod_s = 1.0\n", "targeting.identification.period_s", ""},
      {"[targeting.identification]\ncycles = 1.5\n", "targeting.identification.cycles", ""},
      // ranges: ControllerConfig::validate, named in the file's terms
      {"period_s = 0.5\n", "period_s", "must be in (0, 0.01] s"},
      {"[impedance]\nstiffness_n_m = -1.0\n", "impedance.stiffness_n_m", "must be finite and >= 0"},
      {"[watchdog]\nmax_tick_interval_periods = 0.5\n", "watchdog.max_tick_interval_periods", ""},
      {"[monitor]\nbrake_engage_timeout_ticks = 0\n", "monitor.brake_engage_timeout_ticks", "must be >= 1"},
      {"[targeting]\nclosed_loop_singular_value_ratio = 1.2\n", "targeting.closed_loop_singular_value_ratio",
       "must be in (0, 1]"},
      {"[targeting.identification]\namplitude_m = 0.003\n", "targeting.identification.amplitude_m", "must be in (0, 0.002] m"},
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

std::string temp_path(const std::string& name) {
  return (::testing::TempDir().empty() ? std::string("/tmp/") : ::testing::TempDir()) + std::to_string(::getpid()) +
         "_" + name;
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = temp_path(name);
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

/// The reason load_controller_config gives for path ("" when it loads), with field "(file)" or "(syntax)".
std::string refusal(const std::string& path, const std::string& field) {
  try {
    load_controller_config(path);
  } catch (const ConfigFileError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    return e.reason();
  }
  return "";
}

TEST(ControllerConfigFile, WhatIsNotAGainsFileIsRefusedBeforeItIsParsed) {
  EXPECT_NE(refusal(FREEWRIST_SOURCE_DIR "/config", "(file)").find("is a directory, not a gains file"),
            std::string::npos);
  EXPECT_NE(refusal("/dev/zero", "(file)").find("not a regular file"), std::string::npos);
  EXPECT_NE(refusal("/dev/null", "(file)").find("not a regular file"), std::string::npos);
  const std::string fifo = temp_path("gains.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(refusal(fifo, "(file)").find("not a regular file"), std::string::npos);  // never opened: no hang
  std::remove(fifo.c_str());
  // From Python a path can hold a NUL: the file before it is not read instead.
  EXPECT_NE(refusal(kShipped + std::string("\0.toml", 6), "(file)").find("NUL"), std::string::npos);
  const std::string huge = write_file("huge.toml", "# " + std::string(kMaxConfigFileBytes, 'x') + "\n");
  EXPECT_NE(refusal(huge, "(file)").find("too large"), std::string::npos);
  std::remove(huge.c_str());
}

TEST(ControllerConfigFile, DeepNestingAndBytesThatAreNotUtf8AreSyntaxErrorsNotCrashes) {
  std::string deep_tables = "a = ";
  for (int i = 0; i < 40000; ++i) deep_tables += "{b = ";
  deep_tables += "1" + std::string(40000, '}');
  const std::string deep_arrays = "a = " + std::string(120000, '[') + std::string(120000, ']');
  std::string long_key = "a";
  for (int i = 0; i < 520000; ++i) long_key += ".a";
  const struct {
    std::string text, reason;
  } cases[] = {
      {deep_tables, "nested more than 64 deep at line 1, column 325"},  // the 65th '{' (5 bytes each, after "a = ")
      {deep_arrays, "nested more than 64 deep at line 1, column 69"},
      {long_key + " = 1\n", "more than 64 parts at line 1, column 128"},  // the 64th '.'
      {"[" + long_key + "]\n", "more than 64 parts at line 1, column 129"},
      {"period_s = 0.001\n# caf\xc3\xa9 \xff\n", "not UTF-8 (a TOML file is): byte 0xff at line 2, column 9"},
      {"name = \"\xc0\xaf\"\n", "byte 0xc0 at line 1, column 9"},      // an overlong '/'
      {"name = \"\xed\xa0\x80\"\n", "byte 0xed at line 1, column 9"},  // a surrogate
      {"name = \"\xe2\x82\"\n", "byte 0xe2 at line 1, column 9"},      // cut short
  };
  for (const auto& c : cases) {
    const std::string path = write_file("hostile.toml", c.text);
    const std::string reason = refusal(path, "(syntax)");
    EXPECT_NE(reason.find(c.reason), std::string::npos) << "expected '" << c.reason << "', got '" << reason << "'";
    std::remove(path.c_str());
  }
  // Brackets and dots in strings and comments are not nesting: these reach the
  // schema (which refuses the unknown key), not the nesting guard.
  const std::string quoted = "x = \"" + std::string(200, '[') + "\"\ny = '''" + std::string(200, '{') +
                             "'''\n# " + std::string(200, '[') + "\nz = \"\\\"" + std::string(200, '[') + "\"\n";
  const std::string path = write_file("quoted.toml", quoted);
  EXPECT_NE(refusal(path, "x").find("unknown key"), std::string::npos);
  std::remove(path.c_str());
  // 64 levels are within the guard (cpptoml then parses them; the schema refuses the key).
  const std::string at_limit = write_file("limit.toml", "x = " + std::string(64, '[') + std::string(64, ']') + "\n");
  EXPECT_NE(refusal(at_limit, "x").find("unknown key"), std::string::npos);
  std::remove(at_limit.c_str());
}

}  // namespace
}  // namespace freewrist
