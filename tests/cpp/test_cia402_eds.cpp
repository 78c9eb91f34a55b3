// Commissioning from a drive's EDS/DCF (CiA 306): the shipped EDS of the
// simulated drive is true to it, the objects the backend uses are checked
// against a file with errors naming the file, line and object, a DCF's values
// are written (segmented SDO beyond 4 bytes), and hostile files are refused.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "freewrist/hal/cia402/eds.hpp"
#include "freewrist/sim/cia402_session.hpp"

namespace freewrist {
namespace {

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }
std::string source(const std::string& relative) { return std::string(FREEWRIST_SOURCE_DIR) + "/" + relative; }
const std::string kSimEds = source("config/eds/freewrist_sim_drive.eds");

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The line of a section header in a file (1-based), 0 when absent.
int line_of(const std::string& path, const std::string& header) {
  std::istringstream in(read(path));
  std::string line;
  for (int n = 1; std::getline(in, line); ++n)
    if (line == header) return n;
  return 0;
}

/// The shipped configuration with every drive's eds = path (one bus: 2 ms, as a lab rig).
std::string config_with_eds(const std::string& path) {
  std::string text = read(source("config/apollo_cia402.ini"));
  for (const char* joint : {"[joint1]\n", "[joint2]\n", "[joint3]\n"}) {
    const std::size_t at = text.find(joint);
    text.insert(at + std::string(joint).size(), "eds = " + path + "\n");
  }
  return text;
}

std::string error_of(const std::string& text, const std::string& base = ".") {
  try {
    parse_cia402_config(text, "robot.ini", base);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Cia402Eds, TheShippedEdsDescribesTheSimulatedDrive) {
  const EdsFile eds = EdsFile::load(kSimEds);
  EXPECT_EQ(eds.product_name(), SimulatedCia402Drive::kDeviceName);
  EXPECT_GT(eds.size(), 60u);
  // Every object of the file, uploaded from the simulated drive: it exists,
  // and a number has the file's size; written back where the file says rw.
  InProcessCanBus bus;
  InProcessCanPort& master = bus.add_port(64);
  InProcessCanPort& device = bus.add_port(64);
  SimulatedCia402Drive drive(5, device, true);
  struct Forward : CanListener {
    SimulatedCia402Drive* d;
    void on_can_frame(const CanFrame& f) noexcept override { d->receive(f); }
  } forward;
  forward.d = &drive;
  device.set_listener(&forward);
  int checked = 0;
  for (int index = 0x1000; index <= 0x6FFF; ++index) {
    for (int sub = 0; sub <= 8; ++sub) {
      const EdsObject* o = eds.find(static_cast<std::uint16_t>(index), static_cast<std::uint8_t>(sub));
      if (o == nullptr) continue;
      ASSERT_EQ(master.send(canopen::sdo_upload_request(5, o->index, o->subindex)), CanStatus::kOk);
      CanFrame answer;
      ASSERT_EQ(master.receive(answer), CanStatus::kOk);
      canopen::SdoMessage m;
      ASSERT_TRUE(canopen::decode_sdo_response(answer, m));
      ASSERT_NE(m.kind, canopen::SdoKind::kAbort) << std::hex << index << " sub " << sub << ": abort 0x" << m.abort_code;
      const int bytes = eds_type_bytes(o->data_type);
      if (bytes > 0) {
        ASSERT_EQ(m.kind, canopen::SdoKind::kUploadResponse) << std::hex << index;
        EXPECT_EQ(m.size, bytes) << std::hex << index << " sub " << sub;
      } else {
        // A string: a segmented upload (initiate 0x41, the size indicated); abort it here.
        EXPECT_EQ(answer.data[0], 0x41) << std::hex << index;
        master.send(canopen::sdo_abort(5, o->index, o->subindex, canopen::kAbortGeneral, false));
      }
      ++checked;
    }
  }
  EXPECT_EQ(static_cast<std::size_t>(checked), eds.size() - 12u);  // less the 12 ARRAY/RECORD parents
  // And the backend's needs, for Apollo's plan, are met by it.
  for (int i = 0; i < 3; ++i) EXPECT_NO_THROW(check_eds(eds, cia402_drive_requirements(Cia402Config::apollo(), i)));
}

TEST(Cia402Eds, AVendorFileThatLacksAnObjectIsNamed) {
  const std::string path = source("tests/data/eds/vendor_a.eds");
  const std::string e = error_of(config_with_eds(path));
  EXPECT_TRUE(contains(e, path + ": object 0x60E4 sub 1: missing (additional position actual value, mapped in TPDO2 "
                              "for joint4's encoder)"))
      << e;
  // The same file passes when nothing is read from an auxiliary input (CiA 406 nodes instead).
  Cia402Config c = Cia402Config::apollo();
  c.sync_period_us = 2000;
  for (int w = 0; w < 3; ++w) {
    c.wrist[w].source = WristEncoderSource::kCia406;
    c.wrist[w].node_id = 0x10 + w;
  }
  for (int i = 0; i < 3; ++i) EXPECT_NO_THROW(check_eds(EdsFile::load(path), cia402_drive_requirements(c, i)));
}

TEST(Cia402Eds, AVendorFileWithAnotherTypeIsNamedWithItsLine) {
  const std::string path = source("tests/data/eds/vendor_b.eds");
  const int line = line_of(path, "[6077]");
  ASSERT_GT(line, 0);
  const std::string e = error_of(config_with_eds(path));
  EXPECT_TRUE(contains(e, path + ":" + std::to_string(line) +
                              ": object 0x6077 (Torque actual value): DataType 0x0004 INTEGER32, the backend uses "
                              "INTEGER16 (0x0003): torque actual value, mapped in TPDO1"))
      << e;
}

TEST(Cia402Eds, TheDrivesFileNamesItsEdsRelativeToItself) {
  // "eds = eds/freewrist_sim_drive.eds" in a file in config/ resolves to config/eds/.
  const std::string text = config_with_eds("eds/freewrist_sim_drive.eds");
  const Cia402Config c = parse_cia402_config(text, "robot.ini", source("config"));
  ASSERT_TRUE(c.drives[0].eds);
  EXPECT_EQ(c.drives[0].eds->source(), source("config") + "/eds/freewrist_sim_drive.eds");
  const std::string missing = error_of(config_with_eds("nowhere.eds"), "/tmp");
  EXPECT_TRUE(std::regex_search(missing, std::regex(R"(^robot\.ini:\d+: \[joint1\] eds: /tmp/nowhere\.eds: cannot open)")))
      << missing;
}

TEST(Cia402Eds, ADcfIsWrittenSegmentedWhereAValueNeedsMoreThanFourBytes) {
  Cia402Config c = Cia402Config::apollo();
  c.drives[0].eds = std::make_shared<const EdsFile>(EdsFile::load(source("tests/data/eds/joint1.dcf")));
  Cia402SimSession s(c);
  const std::uint64_t before = s.rig().drive(0).sdo_requests();
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  EXPECT_EQ(s.rig().drive(0).label(), "Apollo joint 1 (shoulder)");
  EXPECT_EQ(s.rig().drive(1).label(), "");  // only joint1 has the DCF
  // 25 bytes: an initiate and four segments (7 + 7 + 7 + 4), beyond the expedited writes.
  EXPECT_GT(s.rig().drive(0).sdo_requests() - before, s.rig().drive(1).sdo_requests());
  EXPECT_EQ(s.rig().drive(0).sdo_requests() - s.rig().drive(1).sdo_requests(), 5u);
  // The device name, read by segmented upload.
  std::string name;
  ASSERT_TRUE(s.backend().read_drive_object(0, canopen::od::kManufacturerDeviceName, 0, name));
  EXPECT_EQ(name, SimulatedCia402Drive::kDeviceName);
  s.run(100);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked);
}

TEST(Cia402Eds, HostileFilesAreRefusedNamingFileLineAndObject) {
  const std::string base = read(kSimEds);
  struct Case {
    std::string from, to, expected;
  } cases[] = {
      {"[6041]\nParameterName=Statusword\nObjectType=0x7\nDataType=0x0006\n",
       "[6041]\nParameterName=Statusword\nObjectType=0x7\n", "object 0x6041: DataType missing"},
      {"[6040]\nParameterName=Controlword\nObjectType=0x7\nDataType=0x0006\nAccessType=rww",
       "[6040]\nParameterName=Controlword\nObjectType=0x7\nDataType=0x0006\nAccessType=readwrite",
       "object 0x6040: AccessType 'readwrite' (expected ro, wo, rw, rwr, rww or const)"},
      {"[6071]\nParameterName=Target torque\nObjectType=0x7\nDataType=0x0003",
       "[6071]\nParameterName=Target torque\nObjectType=0x7\nDataType=sixteen", "object 0x6071: DataType: not a number"},
      {"[1017]\nParameterName=Producer heartbeat time\nObjectType=0x7\nDataType=0x0006\nAccessType=rw\nDefaultValue=0\n",
       "[1017]\nParameterName=Producer heartbeat time\nObjectType=0x7\nDataType=0x0006\nAccessType=rw\nDefaultValue=0\n"
       "ParameterValue=70000\n",
       "object 0x1017: ParameterValue '70000' is not a UNSIGNED16 value"},
      {"[1000]\nParameterName=Device type\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\nDefaultValue=0x00020192\n",
       "[1000]\nParameterName=Device type\nObjectType=0x7\nDataType=0x0007\nAccessType=ro\nDefaultValue=0x00020192\n"
       "ParameterValue=1\n",
       "object 0x1000: ParameterValue given, but AccessType ro cannot be written"},
      {"[6041]\n", "[6041]\n[6041]\n", "[6041]: section given twice"},
  };
  for (const Case& c : cases) {
    std::string text = base;
    const std::size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    try {
      EdsFile::parse(text, "hostile.eds");
      ADD_FAILURE() << "accepted: " << c.expected;
    } catch (const ConfigError& e) {
      EXPECT_TRUE(contains(e.what(), c.expected)) << e.what();
      EXPECT_TRUE(std::regex_search(std::string(e.what()), std::regex(R"(^hostile\.eds:\d+: )"))) << e.what();
    }
  }
  // A DCF value for an object the backend writes itself: refused at configuration.
  std::string dcf = base;
  const std::string hb = "[1017]\nParameterName=Producer heartbeat time\nObjectType=0x7\nDataType=0x0006\nAccessType=rw\nDefaultValue=0\n";
  dcf.replace(dcf.find(hb), hb.size(), hb + "ParameterValue=100\n");
  Cia402Config c = Cia402Config::apollo();
  c.drives[1].eds = std::make_shared<const EdsFile>(EdsFile::parse(dcf, "joint2.dcf"));
  try {
    c.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e.what(), "joint2.dcf:")) << e.what();
    EXPECT_TRUE(contains(e.what(), "object 0x1017 sub 0: has a ParameterValue, but the backend writes it")) << e.what();
  }
  // A label longer than the drive takes: its SDO server aborts, the backend names it.
  std::string longer = read(source("tests/data/eds/joint1.dcf"));
  const std::string label = "ParameterValue=Apollo joint 1 (shoulder)";
  longer.replace(longer.find(label), label.size(), "ParameterValue=" + std::string(60, 'x'));
  Cia402Config l = Cia402Config::apollo();
  l.drives[0].eds = std::make_shared<const EdsFile>(EdsFile::parse(longer, "long.dcf"));
  Cia402SimSession s(l);
  EXPECT_EQ(s.enable(), CommandStatus::kBackendError);
  EXPECT_TRUE(contains(s.backend().error_message(), "node 1 (joint1): SDO abort 0x06070012 on 0x2000:00"))
      << s.backend().error_message();
}

}  // namespace
}  // namespace freewrist
