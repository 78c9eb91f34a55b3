#include "freewrist/hal/cia402/cia402_config.hpp"

#include "freewrist/hal/cia402/canopen.hpp"

#include <cerrno>
#include <cmath>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <vector>

namespace freewrist {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

std::string joint_section(int joint) { return "joint" + std::to_string(joint); }

std::string trim(const std::string& s) {
  const std::size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return std::string();
  const std::size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool parse_integer(const std::string& text, long long& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 0);
  if (errno != 0 || end == text.c_str() || *end != '\0') return false;
  out = v;
  return true;
}

bool parse_number(const std::string& text, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (errno != 0 || end == text.c_str() || *end != '\0') return false;
  out = v;
  return true;
}

/// One key the parser knows: how to store its text, and whether it may be absent.
struct KeySpec {
  std::string key;
  bool required;
  std::function<void(const std::string& value, const std::string& where)> set;
};

[[noreturn]] void fail(const std::string& where, const std::string& reason) { throw ConfigError(where + reason); }

int bits_of(int bytes) { return 47 + 8 * bytes; }
int stuff_of(int bytes) { return (34 + 8 * bytes - 1) / 4; }

}  // namespace

double Cia402DriveConfig::rad_per_count() const noexcept {
  return kTwoPi / (static_cast<double>(encoder_counts_per_motor_rev) * gear_ratio);
}

std::int64_t Cia402DriveConfig::position_counts(double q_rad) const noexcept {
  return position_offset_counts + direction * static_cast<std::int64_t>(std::llround(q_rad / rad_per_count()));
}

double Cia402DriveConfig::position_rad(std::int64_t counts) const noexcept {
  return static_cast<double>(direction) * static_cast<double>(counts - position_offset_counts) * rad_per_count();
}

std::int64_t Cia402DriveConfig::velocity_counts(double qd_rad_s) const noexcept {
  return direction * static_cast<std::int64_t>(std::llround(qd_rad_s / rad_per_count()));
}

double Cia402DriveConfig::velocity_rad_s(std::int64_t counts_per_s) const noexcept {
  return static_cast<double>(direction) * static_cast<double>(counts_per_s) * rad_per_count();
}

double Cia402DriveConfig::joint_nm_per_permille() const noexcept {
  return static_cast<double>(rated_torque_mnm) * gear_ratio * 1e-6;
}

double Cia402WristEncoderConfig::rad_per_count() const noexcept { return kTwoPi / static_cast<double>(counts_per_rev); }

std::int64_t Cia402WristEncoderConfig::counts(double q_rad) const noexcept {
  const std::int64_t c = offset_counts + direction * static_cast<std::int64_t>(std::llround(q_rad / rad_per_count()));
  return ((c % counts_per_rev) + counts_per_rev) % counts_per_rev;
}

double Cia402WristEncoderConfig::angle_rad(std::int64_t reading) const noexcept {
  // Signed difference from the offset, wrapped into [-half, half) of a turn.
  std::int64_t c = (reading - offset_counts) % counts_per_rev;
  if (c < 0) c += counts_per_rev;
  if (c >= (counts_per_rev + 1) / 2) c -= counts_per_rev;
  return static_cast<double>(direction) * static_cast<double>(c) * rad_per_count();
}

Cia402Config Cia402Config::apollo() {
  Cia402Config c;
  c.source = "<built-in apollo>";
  // 4096-line encoders x 4 on each motor, 50:1 gears: 819200 counts per joint
  // revolution (ApolloModel). Rated motor torques 0.2 / 0.4 / 0.2 N m: x 50 =
  // the model's 10 / 20 / 10 N m limits, i.e. exactly 1000 per mille.
  const std::uint32_t rated[kNumActiveJoints] = {200, 400, 200};
  for (int i = 0; i < kNumActiveJoints; ++i) {
    Cia402DriveConfig& d = c.drives[static_cast<std::size_t>(i)];
    d.node_id = i + 1;
    d.gear_ratio = 50.0;
    d.encoder_counts_per_motor_rev = 16384;
    d.rated_torque_mnm = rated[i];
    d.max_torque_permille = 1000;
    d.direction = 1;
    d.position_offset_counts = 0;
  }
  // The 17-bit absolute wrist encoders are wired to the drives' auxiliary
  // encoder inputs: joint4 on drive 1, joint5 on drive 2, joint6 on drive 3.
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    Cia402WristEncoderConfig& w = c.wrist[static_cast<std::size_t>(i)];
    w.source = WristEncoderSource::kDriveAux;
    w.drive = i;
    w.counts_per_rev = 131072;
    w.direction = 1;
    w.offset_counts = 0;
  }
  return c;
}

std::string Cia402Config::where(const std::string& section, const std::string& key) const {
  std::ostringstream os;
  os << source;
  const auto it = lines.find(section + "." + key);
  if (it == lines.end()) {
    const auto sit = lines.find(section);
    if (sit != lines.end()) os << ':' << sit->second;
  } else {
    os << ':' << it->second;
  }
  os << ": [" << section << "] " << key << ": ";
  return os.str();
}

int Cia402Config::aux_wrist_of(int drive) const noexcept {
  for (int w = 0; w < kNumPassiveJoints; ++w) {
    const Cia402WristEncoderConfig& c = wrist[static_cast<std::size_t>(w)];
    if (c.source == WristEncoderSource::kDriveAux && c.drive == drive) return w;
  }
  return -1;
}

Cia402BusLoad Cia402Config::bus_load() const {
  Cia402BusLoad load;
  double bits = bits_of(0);
  double worst = bits_of(0) + stuff_of(0);
  const auto add = [&](int bytes, double per_period) {
    bits += per_period * bits_of(bytes);
    worst += per_period * (bits_of(bytes) + stuff_of(bytes));
  };
  int nodes = 0;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const bool aux = aux_wrist_of(i) >= 0;
    add(4, 1.0);            // RPDO1: controlword + target torque
    add(8, 1.0);            // TPDO1: statusword + position + torque
    add(aux ? 8 : 4, 1.0);  // TPDO2: velocity (+ auxiliary position)
    ++nodes;
  }
  for (const Cia402WristEncoderConfig& w : wrist)
    if (w.source == WristEncoderSource::kCia406) {
      add(4, 1.0);  // TPDO1: position value
      ++nodes;
    }
  if (producer_ms > 0) add(1, nodes * sync_period_us / (1000.0 * producer_ms));
  if (master_producer_ms > 0) add(1, sync_period_us / (1000.0 * master_producer_ms));
  load.bits_per_period = bits;
  load.worst_bits_per_period = worst;
  load.capacity_bits_per_period = static_cast<double>(bitrate) * sync_period_us * 1e-6;
  return load;
}

void Cia402Config::validate() const {
  const auto require = [&](bool ok, const std::string& section, const std::string& key, const std::string& reason) {
    if (!ok) fail(where(section, key), reason);
  };
  require(!interface.empty() && interface.size() < 16, "bus", "interface", "must be 1 to 15 characters");
  static const int kBitrates[] = {10000, 20000, 50000, 125000, 250000, 500000, 800000, 1000000};
  bool known_bitrate = false;
  for (int b : kBitrates) known_bitrate = known_bitrate || b == bitrate;
  require(known_bitrate, "bus", "bitrate",
          "must be a CiA 301 bit rate (10000, 20000, 50000, 125000, 250000, 500000, 800000, 1000000), got " +
              std::to_string(bitrate));
  require(sync_period_us >= 100 && sync_period_us <= 100000, "bus", "sync_period_us",
          "must be in [100, 100000] microseconds (got " + std::to_string(sync_period_us) + ")");
  require(canopen::valid_node_id(master_node_id), "bus", "master_node_id",
          "must be a node id in [1, 127] (got " + std::to_string(master_node_id) + ")");
  require(producer_ms >= 1 && producer_ms <= 65535, "heartbeat", "producer_ms", "must be in [1, 65535] ms");
  require(consumer_timeout_ms > producer_ms && consumer_timeout_ms <= 65535, "heartbeat", "consumer_timeout_ms",
          "must exceed producer_ms (" + std::to_string(producer_ms) + ") and be <= 65535 ms");
  require(master_producer_ms >= 1 && master_producer_ms <= 65535, "heartbeat", "master_producer_ms",
          "must be in [1, 65535] ms");
  require(drive_consumer_timeout_ms > master_producer_ms && drive_consumer_timeout_ms <= 65535, "heartbeat",
          "drive_consumer_timeout_ms",
          "must exceed master_producer_ms (" + std::to_string(master_producer_ms) + ") and be <= 65535 ms");
  require(consumer_timeout_ms * 1000 >= 2 * sync_period_us, "heartbeat", "consumer_timeout_ms",
          "must be at least two SYNC periods");
  require(max_pdo_age_syncs >= 0 && max_pdo_age_syncs <= 1000, "supervision", "max_pdo_age_syncs",
          "must be in [0, 1000] SYNC periods");
  require(sdo_timeout_ms >= 1 && sdo_timeout_ms <= 60000, "timeouts", "sdo_timeout_ms", "must be in [1, 60000] ms");
  require(boot_timeout_ms >= 1 && boot_timeout_ms <= 60000, "timeouts", "boot_timeout_ms",
          "must be in [1, 60000] ms");
  require(transition_timeout_ms * 1000 >= sync_period_us && transition_timeout_ms <= 60000, "timeouts",
          "transition_timeout_ms", "must be in [one SYNC period, 60000 ms]");

  std::set<int> ids{master_node_id};
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    const std::string s = joint_section(i + 1);
    require(canopen::valid_node_id(d.node_id), s, "node_id",
            "must be a node id in [1, 127] (got " + std::to_string(d.node_id) + ")");
    require(ids.insert(d.node_id).second, s, "node_id",
            "node id " + std::to_string(d.node_id) + " is already used by another node or the master");
    std::ostringstream gear;
    gear << d.gear_ratio;
    require(std::isfinite(d.gear_ratio) && d.gear_ratio > 0.0, s, "gear_ratio",
            "must be a finite number > 0 (got " + gear.str() + ")");
    require(d.encoder_counts_per_motor_rev >= 1 && d.encoder_counts_per_motor_rev <= (1LL << 31), s,
            "encoder_counts_per_motor_rev", "must be in [1, 2^31]");
    require(d.rated_torque_mnm >= 1, s, "rated_torque_mnm", "must be >= 1 mN m");
    require(d.max_torque_permille >= 1 && d.max_torque_permille <= 32767, s, "max_torque_permille",
            "must be in [1, 32767]");
    require(d.direction == 1 || d.direction == -1, s, "direction",
            "must be 1 or -1 (got " + std::to_string(d.direction) + ")");
    require(d.position_offset_counts >= INT32_MIN && d.position_offset_counts <= INT32_MAX, s,
            "position_offset_counts", "must fit in 32 bits");
  }
  std::set<int> aux_drives;
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const Cia402WristEncoderConfig& w = wrist[static_cast<std::size_t>(i)];
    const std::string s = joint_section(kNumActiveJoints + 1 + i);
    if (w.source == WristEncoderSource::kDriveAux) {
      require(w.drive >= 0 && w.drive < kNumActiveJoints, s, "drive", "must name joint1, joint2 or joint3");
      require(aux_drives.insert(w.drive).second, s, "drive",
              "joint" + std::to_string(w.drive + 1) + "'s auxiliary encoder input already serves another joint");
    } else {
      require(canopen::valid_node_id(w.node_id), s, "node_id",
              "must be a node id in [1, 127] (got " + std::to_string(w.node_id) + ")");
      require(ids.insert(w.node_id).second, s, "node_id",
              "node id " + std::to_string(w.node_id) + " is already used by another node or the master");
    }
    require(w.counts_per_rev >= 2 && w.counts_per_rev <= (1LL << 31), s, "counts_per_rev", "must be in [2, 2^31]");
    require(w.direction == 1 || w.direction == -1, s, "direction",
            "must be 1 or -1 (got " + std::to_string(w.direction) + ")");
    require(w.offset_counts >= 0 && w.offset_counts < w.counts_per_rev, s, "offset_counts",
            "must be in [0, counts_per_rev)");
  }
  const Cia402BusLoad load = bus_load();
  std::ostringstream os;
  os << "the PDOs, SYNC and heartbeats need " << load.bits_per_period << " bits per SYNC period, more than the "
     << load.capacity_bits_per_period << " the bus carries: raise the bit rate or the SYNC period";
  require(load.nominal() <= 1.0, "bus", "bitrate", os.str());
}

void Cia402Config::validate_against(const ApolloModel& model) const {
  validate();
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    const std::string s = joint_section(i + 1);
    const double per_rev = static_cast<double>(d.encoder_counts_per_motor_rev) * d.gear_ratio;
    const double model_per_rev = model.encoder_counts_per_rev[static_cast<std::size_t>(i)];
    if (std::abs(per_rev - model_per_rev) > 1e-9 * model_per_rev) {
      std::ostringstream os;
      os << d.encoder_counts_per_motor_rev << " counts x gear " << d.gear_ratio << " = " << per_rev
         << " counts per joint revolution, but ApolloModel.encoder_counts_per_rev[" << i << "] = " << model_per_rev;
      fail(where(s, "encoder_counts_per_motor_rev"), os.str());
    }
    const double limit = model.joint_limits[static_cast<std::size_t>(i)].torque_max_nm;
    const double permille = limit / d.joint_nm_per_permille();
    if (permille > d.max_torque_permille + 1e-9) {
      std::ostringstream os;
      os << "the model's torque limit " << limit << " N m is " << permille << " per mille of rated torque ("
         << d.rated_torque_mnm << " mN m x gear " << d.gear_ratio << "), above max_torque_permille "
         << d.max_torque_permille;
      fail(where(s, "rated_torque_mnm"), os.str());
    }
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const Cia402WristEncoderConfig& w = wrist[static_cast<std::size_t>(i)];
    const double model_per_rev = model.encoder_counts_per_rev[static_cast<std::size_t>(kNumActiveJoints + i)];
    if (std::abs(static_cast<double>(w.counts_per_rev) - model_per_rev) > 1e-9 * model_per_rev) {
      std::ostringstream os;
      os << w.counts_per_rev << " counts per revolution, but ApolloModel.encoder_counts_per_rev["
         << kNumActiveJoints + i << "] = " << model_per_rev;
      fail(where(joint_section(kNumActiveJoints + 1 + i), "counts_per_rev"), os.str());
    }
  }
}

Cia402Config parse_cia402_config(const std::string& text, const std::string& source) {
  Cia402Config c = Cia402Config::apollo();
  c.source = source;
  c.lines.clear();
  // Table of sections and keys. Range errors are reported by validate(); here
  // only the syntax (an integer, a number) and int overflow.
  std::map<std::string, std::vector<KeySpec>> sections;
  const auto integer = [&](int& field) {
    return [&field](const std::string& value, const std::string& where) {
      long long v = 0;
      if (!parse_integer(value, v)) fail(where, "must be an integer (got '" + value + "')");
      if (v < INT32_MIN || v > INT32_MAX) fail(where, "out of range (got " + value + ")");
      field = static_cast<int>(v);
    };
  };
  const auto integer64 = [&](std::int64_t& field) {
    return [&field](const std::string& value, const std::string& where) {
      long long v = 0;
      if (!parse_integer(value, v)) fail(where, "must be an integer (got '" + value + "')");
      field = v;
    };
  };
  const auto number = [&](double& field) {
    return [&field](const std::string& value, const std::string& where) {
      if (!parse_number(value, field)) fail(where, "must be a number (got '" + value + "')");
    };
  };
  const auto text_into = [&](std::string& field) {
    return [&field](const std::string& value, const std::string& where) {
      if (value.empty()) fail(where, "must not be empty");
      field = value;
    };
  };
  sections["robot"] = {{"name", true, text_into(c.robot)}};
  sections["bus"] = {{"interface", true, text_into(c.interface)},
                     {"bitrate", true, integer(c.bitrate)},
                     {"sync_period_us", true, integer(c.sync_period_us)},
                     {"master_node_id", true, integer(c.master_node_id)}};
  sections["heartbeat"] = {{"producer_ms", true, integer(c.producer_ms)},
                           {"consumer_timeout_ms", true, integer(c.consumer_timeout_ms)},
                           {"master_producer_ms", true, integer(c.master_producer_ms)},
                           {"drive_consumer_timeout_ms", true, integer(c.drive_consumer_timeout_ms)}};
  sections["supervision"] = {{"max_pdo_age_syncs", true, integer(c.max_pdo_age_syncs)}};
  sections["timeouts"] = {{"sdo_timeout_ms", true, integer(c.sdo_timeout_ms)},
                          {"boot_timeout_ms", true, integer(c.boot_timeout_ms)},
                          {"transition_timeout_ms", true, integer(c.transition_timeout_ms)}};
  for (int i = 0; i < kNumActiveJoints; ++i) {
    Cia402DriveConfig& d = c.drives[static_cast<std::size_t>(i)];
    d.max_torque_permille = 1000;
    d.position_offset_counts = 0;
    sections[joint_section(i + 1)] = {
        {"node_id", true, integer(d.node_id)},
        {"gear_ratio", true, number(d.gear_ratio)},
        {"encoder_counts_per_motor_rev", true, integer64(d.encoder_counts_per_motor_rev)},
        {"rated_torque_mnm", true,
         [&d](const std::string& value, const std::string& where) {
           long long v = 0;
           if (!parse_integer(value, v)) fail(where, "must be an integer number of mN m (got '" + value + "')");
           if (v < 1 || v > 0xFFFFFFFFLL) fail(where, "must be in [1, 2^32 - 1] mN m (got " + value + ")");
           d.rated_torque_mnm = static_cast<std::uint32_t>(v);
         }},
        {"max_torque_permille", false, integer(d.max_torque_permille)},
        {"direction", true, integer(d.direction)},
        {"position_offset_counts", false, integer64(d.position_offset_counts)}};
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    Cia402WristEncoderConfig& w = c.wrist[static_cast<std::size_t>(i)];
    w.offset_counts = 0;
    w.drive = -1;
    w.node_id = 0;
    sections[joint_section(kNumActiveJoints + 1 + i)] = {
        {"source", true,
         [&w](const std::string& value, const std::string& where) {
           if (value == "drive_aux") {
             w.source = WristEncoderSource::kDriveAux;
           } else if (value == "cia406") {
             w.source = WristEncoderSource::kCia406;
           } else {
             fail(where, "must be drive_aux or cia406 (got '" + value + "')");
           }
         }},
        {"drive", false,
         [&w](const std::string& value, const std::string& where) {
           if (value == "joint1" || value == "joint2" || value == "joint3") {
             w.drive = value[5] - '1';
           } else {
             fail(where, "must be joint1, joint2 or joint3 (got '" + value + "')");
           }
         }},
        {"node_id", false, integer(w.node_id)},
        {"counts_per_rev", true, integer64(w.counts_per_rev)},
        {"direction", true, integer(w.direction)},
        {"offset_counts", false, integer64(w.offset_counts)}};
  }

  std::istringstream in(text);
  std::string raw;
  std::string section;
  std::set<std::string> seen;
  int line_number = 0;
  while (std::getline(in, raw)) {
    ++line_number;
    const std::size_t comment = raw.find_first_of("#;");
    const std::string line = trim(comment == std::string::npos ? raw : raw.substr(0, comment));
    if (line.empty()) continue;
    const std::string here = source + ":" + std::to_string(line_number) + ": ";
    if (line.front() == '[') {
      if (line.back() != ']') fail(here, "a section header must end with ']' (got '" + line + "')");
      section = trim(line.substr(1, line.size() - 2));
      if (sections.find(section) == sections.end()) {
        std::string known;
        for (const auto& entry : sections) known += (known.empty() ? "" : ", ") + entry.first;
        fail(here + "[" + section + "]: ", "unknown section (known: " + known + ")");
      }
      if (!seen.insert(section).second) fail(here + "[" + section + "]: ", "section given twice");
      c.lines[section] = line_number;
      continue;
    }
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) fail(here, "expected 'key = value' (got '" + line + "')");
    const std::string key = trim(line.substr(0, eq));
    const std::string value = trim(line.substr(eq + 1));
    if (section.empty()) fail(here + key + ": ", "key outside any [section]");
    const std::string where = here + "[" + section + "] " + key + ": ";
    std::vector<KeySpec>& specs = sections[section];
    KeySpec* spec = nullptr;
    for (KeySpec& s : specs)
      if (s.key == key) spec = &s;
    if (spec == nullptr) {
      std::string known;
      for (const KeySpec& s : specs) known += (known.empty() ? "" : ", ") + s.key;
      fail(where, "unknown key (known: " + known + ")");
    }
    if (!c.lines.emplace(section + "." + key, line_number).second) fail(where, "given twice");
    spec->set(value, where);
  }
  // Required keys and sections.
  for (const auto& entry : sections) {
    if (seen.find(entry.first) == seen.end()) fail(source + ": [" + entry.first + "]: ", "missing section");
    for (const KeySpec& s : entry.second) {
      if (s.required && c.lines.find(entry.first + "." + s.key) == c.lines.end())
        fail(c.where(entry.first, s.key), "missing (required)");
    }
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const Cia402WristEncoderConfig& w = c.wrist[static_cast<std::size_t>(i)];
    const std::string s = joint_section(kNumActiveJoints + 1 + i);
    const bool has_drive = c.lines.count(s + ".drive") != 0;
    const bool has_node = c.lines.count(s + ".node_id") != 0;
    if (w.source == WristEncoderSource::kDriveAux) {
      if (!has_drive) fail(c.where(s, "drive"), "missing (required for source = drive_aux)");
      if (has_node) fail(c.where(s, "node_id"), "only for source = cia406 (this encoder is on a drive)");
    } else {
      if (!has_node) fail(c.where(s, "node_id"), "missing (required for source = cia406)");
      if (has_drive) fail(c.where(s, "drive"), "only for source = drive_aux (this encoder is a CiA 406 node)");
    }
  }
  c.validate();
  return c;
}

Cia402Config load_cia402_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the CiA 402 configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_cia402_config(text.str(), path);
}

}  // namespace freewrist
