#include "freewrist/hal/cia402/cia402_config.hpp"

#include "freewrist/bounded_read.hpp"
#include "freewrist/hal/cia402/can_bits.hpp"
#include "freewrist/hal/cia402/canopen.hpp"
#include "freewrist/hal/cia402/eds.hpp"
#include "freewrist/hal/cia402/ini_reader.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <algorithm>
#include <functional>
#include <iomanip>
#include <set>
#include <sstream>
#include <vector>

namespace freewrist {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

std::string joint_section(int joint) { return "joint" + std::to_string(joint); }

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

bool parse_bool(const std::string& text, bool& out) {
  if (text == "true" || text == "1" || text == "yes") {
    out = true;
    return true;
  }
  if (text == "false" || text == "0" || text == "no") {
    out = false;
    return true;
  }
  return false;
}

std::string percent(double fraction) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1) << 100.0 * fraction << " %";
  return os.str();
}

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
    d.bus = i < 2 ? 0 : 1;  // joint1 and joint2 on can0, joint3 on can1
  }
  // Two buses, velocity actual not mapped, the wrist encoders every 2nd SYNC:
  // 63 % of can0 at 1 kHz with worst-case stuffing (docs/cia402.md, bus plan).
  c.second_interface = "can1";
  c.sync_window_us = 800;
  c.max_worst_case_load = 0.70;
  c.max_pdo_age_syncs = 1;
  c.pdo.velocity_actual = false;
  c.pdo.wrist_every_n_syncs = 2;
  c.pdo.cyclic_controlword = true;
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

int Cia402PlannedFrame::nominal_bits() const { return canbits::nominal_bits(data_bytes); }
int Cia402PlannedFrame::worst_case_bits() const { return canbits::worst_case_bits(data_bytes); }

const Cia402BusLoad& Cia402BusPlan::worst_bus() const { return buses[static_cast<std::size_t>(worst_bus_index())]; }

int Cia402BusPlan::worst_bus_index() const {
  int worst = 0;
  for (std::size_t b = 1; b < buses.size(); ++b)
    if (buses[b].worst_case() > buses[static_cast<std::size_t>(worst)].worst_case()) worst = static_cast<int>(b);
  return worst;
}

std::string Cia402BusPlan::table() const {
  std::ostringstream os;
  for (std::size_t b = 0; b < buses.size(); ++b) {
    const Cia402BusLoad& load = buses[b];
    os << "bus " << b + 1 << " (" << interfaces[b] << "): " << std::llround(load.capacity_bits_per_period)
       << " bits per SYNC period\n";
    os << "  frame                                                    COB-ID  bytes  every     bits  worst  per period\n";
    for (const Cia402PlannedFrame& f : frames) {
      if (f.bus != static_cast<int>(b)) continue;
      std::ostringstream every;
      if (f.on_change) {
        every << "change";
      } else if (f.cyclic) {
        every << (f.every_n_syncs == 1 ? std::string("SYNC") : "1/" + std::to_string(f.every_n_syncs) + ":" + std::to_string(f.phase));
      } else {
        every << "async";
      }
      char id[8];
      std::snprintf(id, sizeof id, "0x%03X", static_cast<unsigned>(f.cob_id));
      os << "  " << std::left << std::setw(56) << f.name << std::right << std::setw(7) << id << std::setw(7)
         << f.data_bytes << std::setw(7) << every.str() << std::setw(9) << f.nominal_bits() << std::setw(7)
         << f.worst_case_bits() << std::setw(12) << std::fixed << std::setprecision(3) << f.per_period << '\n';
      os.unsetf(std::ios::fixed);
    }
    os << std::fixed << std::setprecision(1);
    os << "  worst period: " << load.bits_per_period << " bits nominal (" << percent(load.nominal()) << "), "
       << load.worst_bits_per_period << " with worst-case stuffing (" << percent(load.worst_case()) << ")\n";
    os << "  with every heartbeat at once: " << load.worst_bits_all_heartbeats_per_period
       << " with worst-case stuffing (" << percent(load.worst_bits_all_heartbeats_per_period / load.capacity_bits_per_period)
       << "; they are last in arbitration)\n";
    os << "  with a brake change: " << load.worst_bits_with_events_per_period << " with worst-case stuffing ("
       << percent(load.worst_bits_with_events_per_period / load.capacity_bits_per_period) << ")\n";
    os << "  mean period:  " << load.mean_bits_per_period << " bits nominal ("
       << percent(load.mean_bits_per_period / load.capacity_bits_per_period) << "), " << load.mean_worst_bits_per_period
       << " with worst-case stuffing (" << percent(load.mean_worst_bits_per_period / load.capacity_bits_per_period)
       << ")\n";
    os.unsetf(std::ios::fixed);
  }
  os << "every: SYNC = each SYNC, 1/n:k = every n-th SYNC in the periods k mod n (staggered by the SYNC counter),\n"
        "change = on change only, async = heartbeats (per period: their mean rate)\n";
  os << "ceiling: " << percent(max_worst_case_load) << " worst case on every bus\n";
  return os.str();
}

int Cia402Config::wrist_phase(int wrist_joint) const {
  const int n = pdo.wrist_every_n_syncs;
  if (n <= 1) return 0;
  const auto bus_of = [&](int w) {
    const Cia402WristEncoderConfig& e = wrist[static_cast<std::size_t>(w)];
    return e.source == WristEncoderSource::kDriveAux ? drives[static_cast<std::size_t>(e.drive < 0 ? 0 : e.drive)].bus
                                                     : e.bus;
  };
  int before = 0;
  for (int w = 0; w < wrist_joint; ++w)
    if (bus_of(w) == bus_of(wrist_joint)) ++before;
  return before % n;
}

Cia402BusPlan Cia402Config::bus_plan() const {
  Cia402BusPlan plan;
  plan.max_worst_case_load = max_worst_case_load;
  const int buses = bus_count();
  for (int b = 0; b < buses; ++b) plan.interfaces.push_back(interface_of(b));
  const int counter = sync_counter_overflow() > 0 ? 1 : 0;
  const auto add = [&](const std::string& name, std::uint32_t id, int bus, int bytes, int every, int phase) {
    Cia402PlannedFrame f;
    f.name = name;
    f.cob_id = id;
    f.bus = bus;
    f.data_bytes = bytes;
    f.every_n_syncs = every;
    f.phase = phase;
    f.per_period = 1.0 / every;
    plan.frames.push_back(f);
  };
  const auto heartbeat = [&](const std::string& name, std::uint32_t id, int bus, int period_ms) {
    Cia402PlannedFrame f;
    f.name = name;
    f.cob_id = id;
    f.bus = bus;
    f.data_bytes = 1;
    f.cyclic = false;
    f.per_period = period_ms > 0 ? sync_period_us / (1000.0 * period_ms) : 0.0;
    plan.frames.push_back(f);
  };
  for (int b = 0; b < buses; ++b) add(counter ? "SYNC (with counter)" : "SYNC", canopen::kSyncId, b, counter, 1, 0);
  const int n = pdo.wrist_every_n_syncs;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    const std::string j = joint_section(i + 1);
    const int w = aux_wrist_of(i);
    add(j + (pdo.cyclic_controlword ? " RPDO1 (controlword, target torque)" : " RPDO1 (target torque)"),
        canopen::kRpdo1Base + static_cast<std::uint32_t>(d.node_id), d.bus, pdo.cyclic_controlword ? 4 : 2, 1, 0);
    add(j + " TPDO1 (statusword, position actual, torque actual)",
        canopen::kTpdo1Base + static_cast<std::uint32_t>(d.node_id), d.bus, 8, 1, 0);
    const int tpdo2 = (pdo.velocity_actual ? 4 : 0) + (w >= 0 ? 4 : 0);
    if (tpdo2 > 0) {
      std::string what = pdo.velocity_actual ? (w >= 0 ? " TPDO2 (velocity actual, " + joint_section(kNumActiveJoints + 1 + w) + " encoder)"
                                                         : std::string(" TPDO2 (velocity actual)"))
                                             : " TPDO2 (" + joint_section(kNumActiveJoints + 1 + w) + " encoder)";
      const bool staggered = w >= 0 && !pdo.velocity_actual;
      add(j + what, canopen::kTpdo2Base + static_cast<std::uint32_t>(d.node_id), d.bus, tpdo2, staggered ? n : 1,
          staggered ? wrist_phase(w) : 0);
    }
  }
  for (int w = 0; w < kNumPassiveJoints; ++w) {
    const Cia402WristEncoderConfig& e = wrist[static_cast<std::size_t>(w)];
    if (e.source != WristEncoderSource::kCia406) continue;
    add(joint_section(kNumActiveJoints + 1 + w) + " CiA 406 TPDO1 (position value)",
        canopen::kTpdo1Base + static_cast<std::uint32_t>(e.node_id), e.bus, 4, n, wrist_phase(w));
  }
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    Cia402PlannedFrame f;
    f.name = joint_section(i + 1) + (pdo.cyclic_controlword ? " RPDO2 (brake), on change" : " RPDO2 (controlword, brake), on change");
    f.cob_id = canopen::kRpdo2Base + static_cast<std::uint32_t>(d.node_id);
    f.bus = d.bus;
    f.data_bytes = pdo.cyclic_controlword ? 4 : 6;
    f.cyclic = false;
    f.on_change = true;
    f.per_period = 0.0;
    plan.frames.push_back(f);
  }
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    heartbeat(joint_section(i + 1) + " heartbeat", canopen::kHeartbeatBase + static_cast<std::uint32_t>(d.node_id),
              d.bus, producer_ms);
  }
  for (int w = 0; w < kNumPassiveJoints; ++w) {
    const Cia402WristEncoderConfig& e = wrist[static_cast<std::size_t>(w)];
    if (e.source == WristEncoderSource::kCia406)
      heartbeat(joint_section(kNumActiveJoints + 1 + w) + " heartbeat",
                canopen::kHeartbeatBase + static_cast<std::uint32_t>(e.node_id), e.bus, producer_ms);
  }
  for (int b = 0; b < buses; ++b)
    heartbeat("master heartbeat", canopen::kHeartbeatBase + static_cast<std::uint32_t>(master_node_id), b,
              master_producer_ms);

  for (int b = 0; b < buses; ++b) {
    Cia402BusLoad load;
    load.capacity_bits_per_period = static_cast<double>(bitrate) * sync_period_us * 1e-6;
    double async_nominal = 0.0, async_worst = 0.0, events = 0.0;
    for (const Cia402PlannedFrame& f : plan.frames) {
      if (f.bus != b) continue;
      if (f.on_change) events += f.worst_case_bits();
      load.mean_bits_per_period += f.per_period * f.nominal_bits();
      load.mean_worst_bits_per_period += f.per_period * f.worst_case_bits();
      if (!f.cyclic) {
        async_nominal += f.per_period * f.nominal_bits();
        async_worst += f.per_period * f.worst_case_bits();
      }
    }
    for (int k = 0; k < std::max(1, n); ++k) {
      double nominal = async_nominal, worst = async_worst;
      for (const Cia402PlannedFrame& f : plan.frames) {
        if (f.bus != b || !f.cyclic || k % f.every_n_syncs != f.phase) continue;
        nominal += f.nominal_bits();
        worst += f.worst_case_bits();
      }
      load.bits_per_period = std::max(load.bits_per_period, nominal);
      load.worst_bits_per_period = std::max(load.worst_bits_per_period, worst);
    }
    load.worst_bits_with_events_per_period = load.worst_bits_per_period + events;
    double async_once = 0.0;
    for (const Cia402PlannedFrame& f : plan.frames)
      if (f.bus == b && !f.cyclic && !f.on_change && f.per_period > 0.0) async_once += f.worst_case_bits();
    load.worst_bits_all_heartbeats_per_period = load.worst_bits_per_period - async_worst + async_once;
    plan.buses.push_back(load);
  }
  return plan;
}

Cia402BusLoad Cia402Config::bus_load() const { return bus_plan().worst_bus(); }

std::vector<EdsRequirement> cia402_drive_requirements(const Cia402Config& c, int drive) {
  using P = EdsRequirement::Pdo;
  namespace t = eds_type;
  namespace od = canopen::od;
  std::vector<EdsRequirement> r;
  const auto need = [&](std::uint16_t index, std::uint8_t sub, std::uint16_t type, bool read, bool write, P pdo,
                        const std::string& what) { r.push_back(EdsRequirement{index, sub, type, read, write, pdo, what}); };
  need(od::kDeviceType, 0, t::kUnsigned32, true, false, P::kNone, "device type, read to check the CiA 402 profile");
  need(od::kCobIdSync, 0, t::kUnsigned32, false, true, P::kNone, "COB-ID SYNC, written");
  need(od::kCommunicationCyclePeriod, 0, t::kUnsigned32, false, true, P::kNone, "communication cycle period, written");
  if (c.sync_window_us > 0)
    need(od::kSynchronousWindowLength, 0, t::kUnsigned32, false, true, P::kNone,
         "synchronous window length, written ([bus] sync_window_us)");
  need(od::kConsumerHeartbeat, 1, t::kUnsigned32, false, true, P::kNone, "consumer heartbeat time, written");
  need(od::kProducerHeartbeat, 0, t::kUnsigned16, false, true, P::kNone, "producer heartbeat time, written");
  if (c.sync_counter_overflow() > 0)
    need(od::kSyncCounterOverflow, 0, t::kUnsigned8, false, true, P::kNone,
         "synchronous counter overflow value, written ([pdo] wrist_every_n_syncs > 1)");
  for (int p = 0; p < 2; ++p) {
    const std::string rp = "RPDO" + std::to_string(p + 1), tp = "TPDO" + std::to_string(p + 1);
    need(static_cast<std::uint16_t>(od::kRpdoCommunication + p), 1, t::kUnsigned32, false, true, P::kNone, rp + " COB-ID, written");
    need(static_cast<std::uint16_t>(od::kRpdoCommunication + p), 2, t::kUnsigned8, false, true, P::kNone, rp + " transmission type, written");
    need(static_cast<std::uint16_t>(od::kRpdoMapping + p), 0, t::kUnsigned8, false, true, P::kNone, rp + " mapping count, written");
    need(static_cast<std::uint16_t>(od::kTpdoCommunication + p), 1, t::kUnsigned32, false, true, P::kNone, tp + " COB-ID, written");
    need(static_cast<std::uint16_t>(od::kTpdoCommunication + p), 2, t::kUnsigned8, false, true, P::kNone, tp + " transmission type, written");
    need(static_cast<std::uint16_t>(od::kTpdoMapping + p), 0, t::kUnsigned8, false, true, P::kNone, tp + " mapping count, written");
  }
  const int w = c.aux_wrist_of(drive);
  const bool staggered = w >= 0 && c.sync_counter_overflow() > 0;
  if (staggered)
    need(static_cast<std::uint16_t>(od::kTpdoCommunication + 1), 6, t::kUnsigned8, false, true, P::kNone,
         "TPDO2 SYNC start value, written to stagger the wrist encoders");
  need(od::kControlword, 0, t::kUnsigned16, false, true, P::kRx,
       c.pdo.cyclic_controlword ? "controlword, mapped in RPDO1" : "controlword, mapped in RPDO2");
  need(od::kStatusword, 0, t::kUnsigned16, true, false, P::kTx, "statusword, mapped in TPDO1");
  need(od::kModesOfOperation, 0, t::kInteger8, false, true, P::kNone, "modes of operation, written (10: CST)");
  need(od::kModesOfOperationDisplay, 0, t::kInteger8, true, false, P::kNone, "modes of operation display, read back");
  need(od::kPositionActual, 0, t::kInteger32, true, false, P::kTx, "position actual value, mapped in TPDO1");
  if (c.pdo.velocity_actual)
    need(od::kVelocityActual, 0, t::kInteger32, true, false, P::kTx, "velocity actual value, mapped in TPDO2");
  need(od::kTargetTorque, 0, t::kInteger16, false, true, P::kRx, "target torque, mapped in RPDO1");
  need(od::kMaxTorque, 0, t::kUnsigned16, false, true, P::kNone, "max torque, written");
  need(od::kRatedTorque, 0, t::kUnsigned32, false, true, P::kNone, "motor rated torque, written");
  need(od::kTorqueActual, 0, t::kInteger16, true, false, P::kTx, "torque actual value, mapped in TPDO1");
  if (w >= 0)
    need(od::kAdditionalPositionActual, 1, t::kInteger32, true, false, P::kTx,
         "additional position actual value, mapped in TPDO2 for " + joint_section(kNumActiveJoints + 1 + w) +
             "'s encoder");
  need(od::kDigitalOutputs, 1, t::kUnsigned32, false, true, P::kRx, "digital outputs (brake), mapped in RPDO2");
  return r;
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
  require(second_interface.size() < 16, "bus", "second_interface", "must be at most 15 characters");
  require(second_interface.empty() || second_interface != interface, "bus", "second_interface",
          "must differ from interface (" + interface + ")");
  require(sync_window_us >= 0 && sync_window_us < sync_period_us, "bus", "sync_window_us",
          "must be in [0, sync_period_us) microseconds (got " + std::to_string(sync_window_us) + ")");
  // Above 1: a plan that fits the bus only when stuffing is kind (the nominal load must fit in any case).
  require(std::isfinite(max_worst_case_load) && max_worst_case_load > 0.0 && max_worst_case_load <= 2.0, "bus",
          "max_worst_case_load", "must be a fraction in (0, 2]");
  require(pdo.wrist_every_n_syncs >= 1 && pdo.wrist_every_n_syncs <= 240, "pdo", "wrist_every_n_syncs",
          "must be in [1, 240] (got " + std::to_string(pdo.wrist_every_n_syncs) + ")");
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    require(d.bus == 0 || (d.bus == 1 && !second_interface.empty()), joint_section(i + 1), "bus",
            "must be 1, or 2 with [bus] second_interface set (got " + std::to_string(d.bus + 1) + ")");
    if (pdo.wrist_every_n_syncs > 1 && pdo.velocity_actual && aux_wrist_of(i) >= 0)
      fail(where("pdo", "wrist_every_n_syncs"),
           "joint" + std::to_string(i + 1) + "'s TPDO2 carries velocity actual beside the wrist encoder, which the "
           "controller reads every SYNC: set velocity_actual = false to send it every " +
               std::to_string(pdo.wrist_every_n_syncs) + " SYNCs");
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    const Cia402WristEncoderConfig& w = wrist[static_cast<std::size_t>(i)];
    if (w.source == WristEncoderSource::kCia406)
      require(w.bus == 0 || (w.bus == 1 && !second_interface.empty()), joint_section(kNumActiveJoints + 1 + i), "bus",
              "must be 1, or 2 with [bus] second_interface set (got " + std::to_string(w.bus + 1) + ")");
  }
  const Cia402BusPlan plan = bus_plan();
  for (std::size_t b = 0; b < plan.buses.size(); ++b) {
    const Cia402BusLoad& load = plan.buses[b];
    const std::string on = plan.interfaces[b];
    if (load.nominal() > 1.0) {
      std::ostringstream os;
      os << "the PDOs, SYNC and heartbeats need " << load.bits_per_period << " bits per SYNC period on " << on
         << ", more than the " << load.capacity_bits_per_period
         << " the bus carries: raise the bit rate or the SYNC period";
      fail(where("bus", "bitrate"), os.str());
    }
    if (load.worst_case() > max_worst_case_load + 1e-12) {
      // The costliest frames of the worst period, named.
      std::vector<const Cia402PlannedFrame*> frames;
      for (const Cia402PlannedFrame& f : plan.frames)
        if (f.bus == static_cast<int>(b)) frames.push_back(&f);
      std::stable_sort(frames.begin(), frames.end(), [](const Cia402PlannedFrame* x, const Cia402PlannedFrame* y) {
        return x->per_period * x->worst_case_bits() > y->per_period * y->worst_case_bits();
      });
      std::ostringstream os;
      os << "the plan needs " << load.worst_bits_per_period << " bits per SYNC period on " << on
         << " with worst-case bit stuffing, " << percent(load.worst_case()) << " of " << bitrate << " bit/s x "
         << sync_period_us << " us, above the ceiling " << percent(max_worst_case_load) << "; the costliest frames: ";
      for (std::size_t k = 0; k < frames.size() && k < 3; ++k)
        os << (k ? ", " : "") << frames[k]->name << " " << frames[k]->worst_case_bits() << " bits";
      os << " (options: [pdo] velocity_actual = false, wrist_every_n_syncs, cyclic_controlword = false, a [bus] "
            "second_interface, a higher bit rate or SYNC period; docs/cia402.md)";
      fail(where("bus", "max_worst_case_load"), os.str());
    }
    if (sync_window_us > 0) {
      // The synchronous TPDOs of the worst period must end within the window after the SYNC.
      double after_sync = 0.0;
      for (int k = 0; k < std::max(1, pdo.wrist_every_n_syncs); ++k) {
        double bits = 0.0;
        for (const Cia402PlannedFrame& f : plan.frames)
          if (f.bus == static_cast<int>(b) && f.cyclic && (f.cob_id & 0x780) != canopen::kRpdo1Base &&
              f.cob_id != canopen::kSyncId && k % f.every_n_syncs == f.phase)
            bits += f.worst_case_bits();
        after_sync = std::max(after_sync, bits);
      }
      const double window_bits = static_cast<double>(bitrate) * sync_window_us * 1e-6;
      std::ostringstream os;
      os << "the synchronous TPDOs on " << on << " need up to " << after_sync
         << " bits after the SYNC with worst-case stuffing, more than the window carries (" << window_bits << ")";
      require(after_sync <= window_bits, "bus", "sync_window_us", os.str());
    }
  }
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const Cia402DriveConfig& d = drives[static_cast<std::size_t>(i)];
    if (!d.eds) continue;
    const std::vector<EdsRequirement> needs = cia402_drive_requirements(*this, i);
    check_eds(*d.eds, needs);
    // A DCF value for an object the backend itself writes would undo the configuration.
    for (const EdsObject* o : d.eds->parameter_values())
      for (const EdsRequirement& r : needs)
        if (r.write && r.index == o->index && (r.subindex == o->subindex || o->index == canopen::od::kRpdoMapping ||
                                               o->index == canopen::od::kTpdoMapping)) {
          char id[32];
          std::snprintf(id, sizeof id, "object 0x%04X sub %d", o->index, o->subindex);
          throw ConfigError(d.eds->source() + ":" + std::to_string(o->line) + ": " + id +
                            ": has a ParameterValue, but the backend writes it (" + r.what +
                            "): remove it from the DCF");
        }
  }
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

Cia402Config parse_cia402_config(const std::string& text, const std::string& source, const std::string& base_dir) {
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
  const auto boolean = [&](bool& field) {
    return [&field](const std::string& value, const std::string& where) {
      if (!parse_bool(value, field)) fail(where, "must be true or false (got '" + value + "')");
    };
  };
  const auto bus_number = [&](int& field) {
    return [&field](const std::string& value, const std::string& where) {
      if (value != "1" && value != "2") fail(where, "must be 1 ([bus] interface) or 2 ([bus] second_interface), got '" + value + "'");
      field = value == "1" ? 0 : 1;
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
                     {"master_node_id", true, integer(c.master_node_id)},
                     {"second_interface", false, text_into(c.second_interface)},
                     {"sync_window_us", false, integer(c.sync_window_us)},
                     {"max_worst_case_load", false, number(c.max_worst_case_load)}};
  c.second_interface.clear();
  c.sync_window_us = 0;
  c.max_worst_case_load = 0.70;
  c.pdo = Cia402PdoPlan{};
  sections["pdo"] = {{"velocity_actual", false, boolean(c.pdo.velocity_actual)},
                     {"wrist_every_n_syncs", false, integer(c.pdo.wrist_every_n_syncs)},
                     {"cyclic_controlword", false, boolean(c.pdo.cyclic_controlword)}};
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
    d.bus = 0;
    d.eds.reset();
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
        {"position_offset_counts", false, integer64(d.position_offset_counts)},
        {"bus", false, bus_number(d.bus)},
        {"eds", false,
         [&d, &base_dir](const std::string& value, const std::string& where) {
           if (value.empty()) fail(where, "must name an EDS or DCF file");
           const std::string path = value.front() == '/' ? value : base_dir + "/" + value;
           try {
             d.eds = std::make_shared<const EdsFile>(EdsFile::load(path));
           } catch (const ConfigError& e) {
             fail(where, e.what());
           }
         }}};
  }
  for (int i = 0; i < kNumPassiveJoints; ++i) {
    Cia402WristEncoderConfig& w = c.wrist[static_cast<std::size_t>(i)];
    w.offset_counts = 0;
    w.drive = -1;
    w.node_id = 0;
    w.bus = 0;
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
        {"offset_counts", false, integer64(w.offset_counts)},
        {"bus", false, bus_number(w.bus)}};
  }

  const IniDocument doc = parse_ini(text, source);
  std::set<std::string> seen;
  for (const IniSection& ini : doc.sections) {
    const std::string here = doc.where(ini.line);
    if (sections.find(ini.name) == sections.end()) {
      std::string known;
      for (const auto& entry : sections) known += (known.empty() ? "" : ", ") + entry.first;
      fail(here + "[" + ini.name + "]: ", "unknown section (known: " + known + ")");
    }
    seen.insert(ini.name);
    c.lines[ini.name] = ini.line;
    std::vector<KeySpec>& specs = sections[ini.name];
    for (const IniEntry& entry : ini.entries) {
      const std::string where = doc.where(entry.line) + "[" + ini.name + "] " + entry.key + ": ";
      KeySpec* spec = nullptr;
      for (KeySpec& k : specs)
        if (k.key == entry.key) spec = &k;
      if (spec == nullptr) {
        std::string known;
        for (const KeySpec& k : specs) known += (known.empty() ? "" : ", ") + k.key;
        fail(where, "unknown key (known: " + known + ")");
      }
      c.lines.emplace(ini.name + "." + entry.key, entry.line);
      spec->set(entry.value, where);
    }
  }
  // Required keys and sections.
  for (const auto& entry : sections) {
    if (seen.find(entry.first) == seen.end()) {
      if (entry.first == "pdo") continue;  // optional: the full plan of every SYNC
      fail(source + ": [" + entry.first + "]: ", "missing section");
    }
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
      if (c.lines.count(s + ".bus") != 0)
        fail(c.where(s, "bus"), "only for source = cia406 (this encoder is on its drive's bus)");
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
  const std::size_t slash = path.find_last_of('/');
  return parse_cia402_config(read_config_file(path, "CiA 402 configuration file"), printable_path(path),
                             slash == std::string::npos ? "." : path.substr(0, slash));
}

}  // namespace freewrist
