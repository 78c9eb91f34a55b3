// The robot's CANopen configuration file: the Apollo default, and errors that
// name the file, the line, the field and the reason.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "freewrist/hal/cia402/cia402_config.hpp"

namespace freewrist {
namespace {

std::string apollo_path() {
  // The source tree from CMake (tests/cpp/CMakeLists.txt), not __FILE__: a build through ccache with
  // base_dir compiles relative paths, and a relative __FILE__ does not lead to config/ from ctest's folder.
  return std::string(FREEWRIST_SOURCE_DIR) + "/config/apollo_cia402.ini";
}

std::string apollo_text() {
  std::ifstream in(apollo_path());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The Apollo file with one line replaced (or removed when with is empty).
std::string with_line(const std::string& starting, const std::string& with, int occurrence = 0) {
  std::istringstream in(apollo_text());
  std::ostringstream out;
  std::string line;
  int seen = 0;
  bool done = false;
  while (std::getline(in, line)) {
    if (!done && line.rfind(starting, 0) == 0 && seen++ == occurrence) {
      done = true;
      if (!with.empty()) out << with << '\n';
      continue;
    }
    out << line << '\n';
  }
  EXPECT_TRUE(done) << "no line starts with " << starting;
  return out.str();
}

std::string error_of(const std::string& text) {
  try {
    parse_cia402_config(text, "robot.ini");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Cia402Config, TheApolloFileIsTheBuiltInDefaultAndFitsTheModel) {
  const Cia402Config file = load_cia402_config(apollo_path());
  const Cia402Config builtin = Cia402Config::apollo();
  EXPECT_EQ(file.robot, "apollo");
  EXPECT_EQ(file.interface, builtin.interface);
  EXPECT_EQ(file.bitrate, builtin.bitrate);
  EXPECT_EQ(file.sync_period_us, builtin.sync_period_us);
  EXPECT_EQ(file.master_node_id, builtin.master_node_id);
  EXPECT_EQ(file.producer_ms, builtin.producer_ms);
  EXPECT_EQ(file.consumer_timeout_ms, builtin.consumer_timeout_ms);
  EXPECT_EQ(file.master_producer_ms, builtin.master_producer_ms);
  EXPECT_EQ(file.drive_consumer_timeout_ms, builtin.drive_consumer_timeout_ms);
  EXPECT_EQ(file.max_pdo_age_syncs, builtin.max_pdo_age_syncs);
  EXPECT_EQ(file.sdo_timeout_ms, builtin.sdo_timeout_ms);
  EXPECT_EQ(file.boot_timeout_ms, builtin.boot_timeout_ms);
  EXPECT_EQ(file.transition_timeout_ms, builtin.transition_timeout_ms);
  for (int i = 0; i < 3; ++i) {
    const Cia402DriveConfig &a = file.drives[i], &b = builtin.drives[i];
    EXPECT_EQ(a.node_id, b.node_id);
    EXPECT_EQ(a.gear_ratio, b.gear_ratio);
    EXPECT_EQ(a.encoder_counts_per_motor_rev, b.encoder_counts_per_motor_rev);
    EXPECT_EQ(a.rated_torque_mnm, b.rated_torque_mnm);
    EXPECT_EQ(a.max_torque_permille, b.max_torque_permille);
    EXPECT_EQ(a.direction, b.direction);
    EXPECT_EQ(a.position_offset_counts, b.position_offset_counts);
    const Cia402WristEncoderConfig &w = file.wrist[i], &v = builtin.wrist[i];
    EXPECT_EQ(w.source, v.source);
    EXPECT_EQ(w.drive, v.drive);
    EXPECT_EQ(w.counts_per_rev, v.counts_per_rev);
    EXPECT_EQ(w.direction, v.direction);
    EXPECT_EQ(w.offset_counts, v.offset_counts);
  }
  const ApolloModel model;
  EXPECT_NO_THROW(file.validate_against(model));
  for (int i = 0; i < 3; ++i) {
    // 819200 counts per joint revolution, as the model says.
    EXPECT_DOUBLE_EQ(file.drives[i].rad_per_count(), model.encoder_resolution_rad(i));
    // The model's torque limit is exactly 1000 per mille of the rated torque.
    EXPECT_NEAR(model.joint_limits[i].torque_max_nm / file.drives[i].joint_nm_per_permille(), 1000.0, 1e-9);
    EXPECT_DOUBLE_EQ(file.wrist[i].rad_per_count(), model.encoder_resolution_rad(3 + i));
  }
  EXPECT_EQ(file.second_interface, builtin.second_interface);
  EXPECT_EQ(file.sync_window_us, builtin.sync_window_us);
  EXPECT_EQ(file.max_worst_case_load, builtin.max_worst_case_load);
  EXPECT_EQ(file.pdo.velocity_actual, builtin.pdo.velocity_actual);
  EXPECT_EQ(file.pdo.wrist_every_n_syncs, builtin.pdo.wrist_every_n_syncs);
  EXPECT_EQ(file.pdo.cyclic_controlword, builtin.pdo.cyclic_controlword);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(file.drives[i].bus, builtin.drives[i].bus);
  // 1 kHz on two 1 Mbit/s buses, the busier at 63 % with worst-case stuffing
  // (docs/cia402.md; test_cia402_bus_plan.cpp checks every frame of it).
  const Cia402BusLoad load = file.bus_load();
  EXPECT_NEAR(load.worst_bits_per_period, 629.75, 1e-9);
  EXPECT_LE(load.worst_case(), 0.70);
}

TEST(Cia402Config, TheFileIsReadBoundedAndOnlyIfItIsARegularFile) {
  const auto refused = [](const std::string& path, const std::string& reason) {
    try {
      load_cia402_config(path);
      ADD_FAILURE() << path << " was accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
    }
  };
  refused("/dev/zero", "not a regular file");  // was read without bound: std::bad_alloc
  refused("/tmp", "is a directory");
  refused(std::string("/etc/passwd\0.ini", 15), "NUL byte");
  refused(std::string("\0", 1), "NUL byte");  // the message was empty (cut at the NUL)
  refused("", "path is empty");
  refused("/nonexistent-dir/apollo.ini", "/nonexistent-dir/apollo.ini");
  const std::string big = ::testing::TempDir() + "freewrist_big.ini";
  {
    std::ofstream out(big);
    out << std::string((1u << 20) + 1, '#');
  }
  refused(big, "too large");
  std::remove(big.c_str());
}

TEST(Cia402Config, CountsAndAnglesShareOneConvention) {
  Cia402DriveConfig d;
  d.direction = -1;
  d.position_offset_counts = 12345;
  const double r = d.rad_per_count();
  for (double q : {0.0, 0.7, -1.3, 2.9}) {
    const std::int64_t c = d.position_counts(q);
    EXPECT_EQ(c, 12345 - std::llround(q / r)) << q;
    EXPECT_NEAR(d.position_rad(c), q, 0.5 * r) << q;  // back within half a count
    EXPECT_NEAR(d.velocity_rad_s(d.velocity_counts(q)), q, 0.5 * r) << q;
  }
  EXPECT_EQ(d.velocity_counts(10 * r), -10);

  Cia402WristEncoderConfig w;
  w.counts_per_rev = 1000;
  w.offset_counts = 990;
  w.direction = -1;
  const double wr = w.rad_per_count();
  for (double q : {0.0, 0.1, -0.1, 3.0, -3.0}) {
    const std::int64_t c = w.counts(q);
    EXPECT_GE(c, 0);
    EXPECT_LT(c, 1000);  // single-turn: wraps past the offset
    EXPECT_NEAR(w.angle_rad(c), q, 0.5 * wr) << q;
  }
  EXPECT_EQ(w.counts(0.0), 990);
  EXPECT_EQ(w.counts(-20 * wr), 10);  // 990 + 20 wraps to 10

  const Cia402Config apollo = Cia402Config::apollo();
  int on_drives = 0;
  for (int drive = 0; drive < 3; ++drive) {
    const int wrist = apollo.aux_wrist_of(drive);
    if (wrist >= 0) {
      ++on_drives;
      EXPECT_EQ(apollo.wrist[wrist].source, WristEncoderSource::kDriveAux);
      EXPECT_EQ(apollo.wrist[wrist].drive, drive);
    }
  }
  EXPECT_EQ(on_drives, 3);  // Apollo: each wrist encoder on a drive's auxiliary input
  Cia402Config none = apollo;
  for (Cia402WristEncoderConfig& e : none.wrist) e.source = WristEncoderSource::kCia406;
  for (int drive = 0; drive < 3; ++drive) EXPECT_EQ(none.aux_wrist_of(drive), -1);
}

TEST(Cia402Config, MissingFieldNamesFileLineSectionAndKey) {
  const std::string e = error_of(with_line("rated_torque_mnm = 400", ""));
  EXPECT_TRUE(std::regex_search(e, std::regex(R"(^robot\.ini:\d+: \[joint2\] rated_torque_mnm: missing \(required\))")))
      << e;
  // Without its header, [timeouts]' keys fall into [supervision]: unknown there.
  const std::string no_header = error_of(with_line("[timeouts]", ""));
  EXPECT_NE(no_header.find("[supervision] sdo_timeout_ms: unknown key"), std::string::npos) << no_header;
  const std::string no_section = error_of(with_line("[heartbeat]", "[heartbeat_typo]"));
  EXPECT_NE(no_section.find("[heartbeat_typo]: unknown section"), std::string::npos) << no_section;
  const std::string aux = error_of(with_line("drive = joint2", ""));
  EXPECT_NE(aux.find("[joint5] drive: missing (required for source = drive_aux)"), std::string::npos) << aux;
}

TEST(Cia402Config, BadValuesAreNamedWithTheirReason) {
  struct Case {
    const char* line;
    const char* replacement;
    int occurrence;
    const char* expected;
  } cases[] = {
      {"gear_ratio = 50", "gear_ratio = -50", 1, "[joint2] gear_ratio: must be a finite number > 0 (got -50)"},
      {"gear_ratio = 50", "gear_ratio = fifty", 0, "[joint1] gear_ratio: must be a number (got 'fifty')"},
      {"node_id = 3", "node_id = 2", 0, "[joint3] node_id: node id 2 is already used by another node or the master"},
      {"node_id = 1", "node_id = 128", 0, "[joint1] node_id: must be a node id in [1, 127] (got 128)"},
      {"direction = 1", "direction = 2", 0, "[joint1] direction: must be 1 or -1 (got 2)"},
      {"bitrate = ", "bitrate = 999999", 0, "[bus] bitrate: must be a CiA 301 bit rate"},
      {"consumer_timeout_ms", "consumer_timeout_ms = 10", 0, "[heartbeat] consumer_timeout_ms: must exceed producer_ms (20)"},
      {"source = drive_aux", "source = usb", 0, "[joint4] source: must be drive_aux or cia406 (got 'usb')"},
      {"drive = joint3", "drive = joint1", 0, "[joint6] drive: joint1's auxiliary encoder input already serves another joint"},
      {"sync_period_us", "sync_period_us = 50", 0, "[bus] sync_period_us: must be in [100, 100000]"},
      {"max_pdo_age_syncs", "max_pdo_age_syncs = 1.5", 0, "[supervision] max_pdo_age_syncs: must be an integer (got '1.5')"},
      {"bitrate = ", "bitrate = 125000", 0, "[bus] bitrate: the PDOs, SYNC and heartbeats need"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(with_line(c.line, c.replacement, c.occurrence));
    EXPECT_NE(e.find(c.expected), std::string::npos) << "expected: " << c.expected << "\n     got: " << e;
    EXPECT_TRUE(std::regex_search(e, std::regex(R"(^robot\.ini:\d+: )"))) << e;
  }
}

TEST(Cia402Config, UnknownAndDuplicateKeysAreErrors) {
  const std::string e = error_of(with_line("gear_ratio = 50", "gear_ratio = 50\ngear_ration = 50", 2));
  EXPECT_TRUE(std::regex_search(e, std::regex(R"(^robot\.ini:\d+: \[joint3\] gear_ration: unknown key \(known: node_id, gear_ratio)")))
      << e;
  const std::string dup = error_of(with_line("gear_ratio = 50", "gear_ratio = 50\ngear_ratio = 51", 0));
  EXPECT_NE(dup.find("[joint1] gear_ratio: given twice"), std::string::npos) << dup;
  EXPECT_NE(error_of("[bus\n").find("robot.ini:1: a section header must end with ']'"), std::string::npos);
  EXPECT_NE(error_of("interface = can0\n").find("robot.ini:1: interface: key outside any [section]"), std::string::npos);
  EXPECT_NE(error_of("[bus]\njust words\n").find("robot.ini:2: expected 'key = value'"), std::string::npos);
  EXPECT_NE(error_of("").find("robot.ini: [bus]: missing section"), std::string::npos) << error_of("");
  // Only for the other source.
  const std::string both = error_of(with_line("drive = joint1", "drive = joint1\nnode_id = 9"));
  EXPECT_NE(both.find("[joint4] node_id: only for source = cia406"), std::string::npos) << both;
}

TEST(Cia402Config, HexadecimalCia406AndTheModelCheck) {
  // One more node does not fit the ceiling at a 1 ms SYNC on 1 Mbit/s: 2 ms.
  std::string t = with_line("sync_period_us", "sync_period_us = 2000");
  t.replace(t.find("[joint6]\nsource = drive_aux\ndrive = joint3"), std::string("[joint6]\nsource = drive_aux\ndrive = joint3").size(),
            "[joint6]\nsource = cia406\nnode_id = 0x20");
  const Cia402Config c = parse_cia402_config(t, "robot.ini");
  EXPECT_EQ(c.wrist[2].source, WristEncoderSource::kCia406);
  EXPECT_EQ(c.wrist[2].node_id, 32);
  std::string fast = t;
  fast.replace(fast.find("sync_period_us = 2000"), 21, "sync_period_us = 1000");
  // can0 then carries joint1, joint2 and the CiA 406 node of joint6: 728 bits worst case, 72.8 %.
  EXPECT_NE(error_of(fast).find("[bus] max_worst_case_load: the plan needs 728 bits per SYNC period on can0 with "
                                "worst-case bit stuffing, 72.8 % of 1000000 bit/s x 1000 us, above the ceiling 70.0 %; "
                                "the costliest frames: joint1 TPDO1"),
            std::string::npos)
      << error_of(fast);
  EXPECT_EQ(parse_cia402_config(with_line("master_node_id", "master_node_id = 0x7E"), "r").master_node_id, 126);
  // A gear or encoder that disagrees with the model, and a rated torque too small for its limit.
  Cia402Config g = c;
  g.drives[1].gear_ratio = 100;
  try {
    g.validate_against(ApolloModel{});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("[joint2] encoder_counts_per_motor_rev: 16384 counts x gear 100 = 1.6384e+06"),
              std::string::npos) << e.what();
  }
  Cia402Config r = Cia402Config::apollo();
  r.drives[0].rated_torque_mnm = 100;
  try {
    r.validate_against(ApolloModel{});
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("[joint1] rated_torque_mnm: the model's torque limit 10 N m is 2000 per mille"),
              std::string::npos) << e.what();
  }
  EXPECT_THROW(load_cia402_config("/nonexistent/robot.ini"), ConfigError);
}

}  // namespace
}  // namespace freewrist
