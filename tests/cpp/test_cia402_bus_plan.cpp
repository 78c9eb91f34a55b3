// The CAN bus plan and the bit-counting simulated bus: frame lengths against
// an independent bit-by-bit encoder, the plan's loads worked out by hand for
// the shipped configuration, every option of [pdo] and a second interface
// exercised by the simulated drives, 10^5 cycles of the shipped plan with no
// missed SYNC deadline, and an overload at run time ending in a latched
// FAULT that names the late node.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "freewrist/hal/cia402/can_bits.hpp"
#include "freewrist/sim/cia402_session.hpp"

namespace freewrist {
namespace {

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// ---- an independent encoder: the frame as a list of bits ------------------------------

std::vector<int> frame_bits(const CanFrame& f) {
  std::vector<int> bits{0};  // SOF
  for (int b = 10; b >= 0; --b) bits.push_back((f.id >> b) & 1);
  bits.insert(bits.end(), {0, 0, 0});  // RTR (data frame), IDE, r0
  for (int b = 3; b >= 0; --b) bits.push_back((f.dlc >> b) & 1);
  for (int i = 0; i < f.dlc; ++i)
    for (int b = 7; b >= 0; --b) bits.push_back((f.data[i] >> b) & 1);
  return bits;
}

/// CRC-15 as the remainder of M(x) x^15 divided by x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1
/// (long division, not the shift register the library uses).
std::vector<int> crc_by_division(const std::vector<int>& message) {
  const int g[16] = {1, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1};  // x^15 .. x^0
  std::vector<int> r = message;
  r.insert(r.end(), 15, 0);
  for (std::size_t i = 0; i + 15 < r.size(); ++i)
    if (r[i] == 1)
      for (int k = 0; k < 16; ++k) r[i + static_cast<std::size_t>(k)] ^= g[k];
  return std::vector<int>(r.end() - 15, r.end());
}

/// The frame on the wire: stuffed SOF..CRC, then the 13 fixed bits.
int reference_length(const CanFrame& f) {
  std::vector<int> bits = frame_bits(f);
  const std::vector<int> crc = crc_by_division(bits);
  bits.insert(bits.end(), crc.begin(), crc.end());
  std::vector<int> wire;
  for (int bit : bits) {
    wire.push_back(bit);
    const std::size_t n = wire.size();
    // Five equal bits on the wire (a stuff bit counts in the run it starts): a complement follows.
    if (n >= 5 && wire[n - 1] == wire[n - 2] && wire[n - 2] == wire[n - 3] && wire[n - 3] == wire[n - 4] &&
        wire[n - 4] == wire[n - 5])
      wire.push_back(1 - bit);
  }
  return static_cast<int>(wire.size()) + 13;
}

TEST(CanBits, ExactLengthIsABitByBitStuffingBoundedByTheWorstCase) {
  // 47 + 8 n nominal, + floor((34 + 8 n - 1) / 4) at worst (Davis et al. 2007, g = 34).
  for (int n = 0; n <= 8; ++n) {
    EXPECT_EQ(canbits::nominal_bits(n), 47 + 8 * n);
    EXPECT_EQ(canbits::worst_case_bits(n), 47 + 8 * n + (33 + 8 * n) / 4);
  }
  EXPECT_EQ(canbits::worst_case_bits(8), 135);
  EXPECT_EQ(canbits::worst_case_bits(0), 55);
  std::mt19937 rng(402);
  std::uniform_int_distribution<int> byte(0, 255), id(0, 0x7FF), len(0, 8), pick(0, 3);
  std::vector<int> most_stuffing(9, 0);
  for (int k = 0; k < 40000; ++k) {
    CanFrame f;
    f.id = static_cast<std::uint32_t>(id(rng));
    f.dlc = static_cast<std::uint8_t>(len(rng));
    // Random bytes, and runs of equal bits (0x00, 0xFF, 0x0F ...) that stuffing feeds on.
    for (int i = 0; i < 8; ++i) {
      const int kind = pick(rng);
      f.data[i] = static_cast<std::uint8_t>(kind == 0 ? 0x00 : kind == 1 ? 0xFF : kind == 2 ? 0x0F : byte(rng));
    }
    if (pick(rng) == 0) f.id = pick(rng) == 0 ? 0x000 : 0x7FF;
    const int exact = canbits::exact_bits(f);
    ASSERT_EQ(exact, reference_length(f)) << std::hex << f.id << " dlc " << int(f.dlc);
    EXPECT_LE(exact, canbits::worst_case_bits(f.dlc));
    EXPECT_GE(exact, canbits::nominal_bits(f.dlc));
    most_stuffing[f.dlc] = std::max(most_stuffing[f.dlc], exact - canbits::nominal_bits(f.dlc));
  }
  for (int n = 0; n <= 8; ++n) {
    EXPECT_LE(most_stuffing[static_cast<std::size_t>(n)], canbits::worst_case_stuff_bits(n)) << n;
    EXPECT_GE(most_stuffing[static_cast<std::size_t>(n)], 2) << n;  // the hostile frames do stuff
  }
  EXPECT_EQ(canbits::exact_bits(canopen::sync_frame()), reference_length(canopen::sync_frame()));
}

// ---- the plan ---------------------------------------------------------------------------

/// The plan before these options: one bus, velocity actual in TPDO2, every
/// frame every SYNC, the controlword cyclic (docs/cia402.md's 961 bits).
Cia402Config legacy_plan() {
  Cia402Config c = Cia402Config::apollo();
  c.second_interface.clear();
  c.drives[2].bus = 0;
  c.pdo = Cia402PdoPlan{};
  c.max_pdo_age_syncs = 2;
  c.sync_window_us = 0;
  return c;
}

TEST(Cia402BusPlan, TheShippedPlanFrameByFrame) {
  const Cia402BusPlan plan = Cia402Config::apollo().bus_plan();
  ASSERT_EQ(plan.buses.size(), 2u);
  // can0 (joint1, joint2) at worst: SYNC with counter 1 B (55 + 10 = 65), RPDO1
  // 4 B (79 + 16 = 95) x 2, TPDO1 8 B (111 + 24 = 135) x 2, one wrist TPDO2 4 B
  // (95: joint1's and joint2's alternate), heartbeats of 2 drives and the
  // master every 20 ms: 3 x 65 / 20 = 9.75.
  EXPECT_NEAR(plan.buses[0].worst_bits_per_period, 65 + 2 * 95 + 2 * 135 + 95 + 9.75, 1e-9);
  EXPECT_NEAR(plan.buses[0].bits_per_period, 55 + 2 * 79 + 2 * 111 + 79 + 3 * 55 / 20.0, 1e-9);
  EXPECT_NEAR(plan.buses[0].worst_case(), 0.62975, 1e-9);
  // The mean is the same: one wrist TPDO2 in every period.
  EXPECT_NEAR(plan.buses[0].mean_worst_bits_per_period, 629.75, 1e-9);
  // can1 (joint3): its wrist TPDO2 every 2nd period.
  EXPECT_NEAR(plan.buses[1].worst_bits_per_period, 65 + 95 + 135 + 95 + 2 * 65 / 20.0, 1e-9);
  EXPECT_NEAR(plan.buses[1].mean_worst_bits_per_period, 65 + 95 + 135 + 95 / 2.0 + 2 * 65 / 20.0, 1e-9);
  // Every heartbeat in one period instead of their mean: 620 + 3 x 65.
  EXPECT_NEAR(plan.buses[0].worst_bits_all_heartbeats_per_period, 620 + 3 * 65, 1e-9);
  // A brake change adds its two RPDO2 (4 B) on can0.
  EXPECT_NEAR(plan.buses[0].worst_bits_with_events_per_period, 629.75 + 2 * 95, 1e-9);
  EXPECT_EQ(plan.worst_bus_index(), 0);
  const std::string table = plan.table();
  EXPECT_TRUE(contains(table, "bus 1 (can0)")) << table;
  EXPECT_TRUE(contains(table, "bus 2 (can1)")) << table;
  EXPECT_TRUE(contains(table, "joint2 TPDO2 (joint5 encoder)")) << table;
  EXPECT_TRUE(contains(table, "63.0 %")) << table;
}

TEST(Cia402BusPlan, ThePlanBeforeTheOptionsIsRefusedNamingItsCostliestFrames) {
  Cia402Config c = legacy_plan();
  const Cia402BusLoad load = c.bus_load();
  EXPECT_NEAR(load.bits_per_period, 47 + 3 * 79 + 3 * 111 + 3 * 111 + 4 * 55 / 20.0, 1e-9);  // 961
  EXPECT_NEAR(load.worst_bits_per_period, 55 + 3 * 95 + 6 * 135 + 4 * 65 / 20.0, 1e-9);     // 1163
  c.max_worst_case_load = 0.70;
  try {
    c.validate();
    FAIL() << "a plan at 116 % was accepted";
  } catch (const ConfigError& e) {
    const std::string m = e.what();
    EXPECT_TRUE(contains(m, "[bus] max_worst_case_load: the plan needs 1163 bits per SYNC period on can0 with "
                            "worst-case bit stuffing, 116.3 %"))
        << m;
    EXPECT_TRUE(contains(m, "the costliest frames: joint1 TPDO1 (statusword, position actual, torque actual) 135 bits"))
        << m;
  }
}

TEST(Cia402BusPlan, EachOptionSavesTheBitsItShould) {
  Cia402Config base = legacy_plan();
  base.max_worst_case_load = 2.0;
  EXPECT_NO_THROW(base.validate());
  const double legacy = base.bus_load().worst_bits_per_period;
  {  // velocity actual dropped: TPDO2 8 -> 4 bytes on each drive
    Cia402Config c = base;
    c.pdo.velocity_actual = false;
    EXPECT_NEAR(legacy - c.bus_load().worst_bits_per_period, 3 * (135 - 95), 1e-9);
  }
  {  // and the wrist TPDO2 every 3rd SYNC, staggered: one per period, the SYNC gains its counter byte
    Cia402Config c = base;
    c.pdo.velocity_actual = false;
    c.pdo.wrist_every_n_syncs = 3;
    const Cia402BusPlan plan = c.bus_plan();
    EXPECT_NEAR(legacy - plan.buses[0].worst_bits_per_period, 3 * (135 - 95) + 2 * 95 - 10, 1e-9);
    for (int w = 0; w < 3; ++w) EXPECT_EQ(c.wrist_phase(w), w);
    // Staggered by phase: every period carries exactly one.
    EXPECT_NEAR(plan.buses[0].worst_bits_per_period, plan.buses[0].mean_worst_bits_per_period, 1e-9);
  }
  {  // the 16-bit RPDO1 (target torque alone): 4 -> 2 bytes on each drive
    Cia402Config c = base;
    c.pdo.cyclic_controlword = false;
    EXPECT_NEAR(legacy - c.bus_load().worst_bits_per_period, 3 * (95 - 75), 1e-9);
  }
  {  // a second interface for joint3: its three frames and its heartbeat leave can0, can1 gets a SYNC and the master's heartbeat
    Cia402Config c = base;
    c.second_interface = "can1";
    c.drives[2].bus = 1;
    const Cia402BusPlan plan = c.bus_plan();
    EXPECT_NEAR(legacy - plan.buses[0].worst_bits_per_period, 95 + 135 + 135 + 65 / 20.0, 1e-9);
    EXPECT_NEAR(plan.buses[1].worst_bits_per_period, 55 + 95 + 135 + 135 + 2 * 65 / 20.0, 1e-9);
  }
  // Velocity kept in a TPDO2 sent every n-th SYNC is refused (the controller reads it every SYNC).
  Cia402Config bad = base;
  bad.pdo.wrist_every_n_syncs = 2;
  try {
    bad.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e.what(), "[pdo] wrist_every_n_syncs: joint1's TPDO2 carries velocity actual")) << e.what();
  }
  // A window too short for the TPDOs after the SYNC.
  Cia402Config window = Cia402Config::apollo();
  window.sync_window_us = 300;
  try {
    window.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_TRUE(contains(e.what(), "[bus] sync_window_us: the synchronous TPDOs on can0 need up to 365 bits"))
        << e.what();
  }
}

// ---- the bit-counting simulated bus --------------------------------------------------------

TEST(Cia402SimulatedBus, TheShippedPlanRuns100000CyclesWithoutAMissedDeadline) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  const Cia402BusPlan plan = s.backend().config().bus_plan();
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 2.0, -3.0;
  s.run(50000, push);
  ASSERT_EQ(s.supervisor().mode(), Mode::kLocked) << s.backend().error_message();
  ASSERT_EQ(s.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  push << 0.0, 0.3, 0.0;
  s.run(50000, push);
  EXPECT_NE(s.supervisor().mode(), Mode::kFault) << s.backend().error_message();
  for (int b = 0; b < 2; ++b) {
    const InProcessCanBus::Statistics& st = s.bus(b).statistics();
    EXPECT_EQ(st.periods, 100000u);
    EXPECT_EQ(st.late_cyclic_frames, 0u) << "bus " << b;
    EXPECT_EQ(st.late_frames, 0u) << "bus " << b;
    EXPECT_EQ(st.dropped_frames, 0u);
    // The same frames as the plan: its mean with worst-case stuffing, to the
    // heartbeats' phase (a 20 ms producer over 100 s); never above its worst period.
    EXPECT_NEAR(st.mean_worst_bits, plan.buses[static_cast<std::size_t>(b)].mean_worst_bits_per_period, 0.05) << b;
    // The heartbeats all fall in one period every 20 ms (the nodes started together):
    // the worst period with all of them, never more.
    EXPECT_LE(st.max_worst_bits, plan.buses[static_cast<std::size_t>(b)].worst_bits_all_heartbeats_per_period + 1e-9)
        << b;
    if (b == 0) {  // on can0 every period has a wrist TPDO2, so the heartbeats' period is the worst
      EXPECT_NEAR(st.max_worst_bits, plan.buses[0].worst_bits_all_heartbeats_per_period, 1e-9);
    }
    EXPECT_LE(st.max_bits, st.max_worst_bits);
    RecordProperty("bus" + std::to_string(b + 1) + "_mean_bits", std::to_string(st.mean_bits));
    const double cap = s.bus(b).capacity_bits_per_period();
    std::printf("bus %d: %llu periods, exact bits mean %.1f (%.1f %%) max %.0f (%.1f %%); worst-case stuffing mean %.1f "
                "(%.1f %%) max %.0f (%.1f %%); late cyclic frames %llu\n",
                b + 1, static_cast<unsigned long long>(st.periods), st.mean_bits, 100 * st.mean_bits / cap, st.max_bits,
                100 * st.max_bits / cap, st.mean_worst_bits, 100 * st.mean_worst_bits / cap, st.max_worst_bits,
                100 * st.max_worst_bits / cap, static_cast<unsigned long long>(st.late_cyclic_frames));
  }
  EXPECT_EQ(s.rig().window_discards(), 0u);
  EXPECT_EQ(s.backend().late_tpdos(), 0u);
  EXPECT_EQ(s.rig().syncs(), s.backend().syncs_sent());
}

TEST(Cia402SimulatedBus, OneErrorFramePerPeriodFitsTheShippedPlanNotTheOldOne) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  s.bus(0).set_error_frames_per_period(1);
  s.bus(1).set_error_frames_per_period(1);
  s.run(5000);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked) << s.backend().error_message();
  EXPECT_EQ(s.bus(0).statistics().error_frames, 5000u);
  EXPECT_EQ(s.bus(0).statistics().late_cyclic_frames, 0u);
  EXPECT_EQ(s.rig().window_discards(), 0u);

  Cia402Config old = legacy_plan();
  old.max_worst_case_load = 2.0;  // 116 % worst case, 96 % nominal: accepted only with the ceiling lifted
  Cia402SimSession t(old);
  ASSERT_EQ(t.enable(), CommandStatus::kAccepted) << t.backend().error_message();
  // Its frames as stuffed on the wire exceed the 1000 bits of a period even
  // without an error frame: a TPDO arrives after the read, a latched FAULT.
  const long long ticks = t.ticks_until_fault(1000);
  ASSERT_GE(ticks, 1) << "the 96 % plan ran 1000 cycles";
  RecordProperty("legacy_plan_ticks_to_fault", std::to_string(ticks));
  EXPECT_GT(t.bus(0).statistics().late_cyclic_frames, 0u);
  EXPECT_EQ(t.backend().fault().kind, Cia402FaultKind::kStalePdo) << t.backend().error_message();
  EXPECT_TRUE(contains(t.backend().error_message(), "arrived after the read of its cycle")) << t.backend().error_message();
  EXPECT_GT(t.backend().late_tpdos(), 0u);
  std::printf("the 96 %% plan: FAULT after %lld ticks: %s\n", ticks, t.backend().error_message());
}

TEST(Cia402SimulatedBus, AnOverloadAtRunTimeLatchesAFaultNamingTheLateNodeWithinTwoCycles) {
  for (bool window : {true, false}) {
    Cia402Config c = Cia402Config::apollo();
    if (!window) c.sync_window_us = 0;
    Cia402SimSession s(c);
    ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
    s.run(100);
    // A foreign node answers each SYNC on can0 with five 8-byte frames that outrank every TPDO.
    s.rig().inject_foreign_frames(0, 5);
    const long long ticks = s.ticks_until_fault(50);
    ASSERT_GE(ticks, 1) << "window " << window;
    EXPECT_LE(ticks, 2) << "window " << window << ": " << s.backend().error_message();
    // The lowest-priority TPDO1 on can0 is joint2's (0x182).
    EXPECT_TRUE(contains(s.backend().error_message(), "node 2 (joint2)")) << s.backend().error_message();
    if (window) {
      EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kEmergency);
      EXPECT_EQ(s.backend().fault().emcy_code, 0x8100);
      EXPECT_GT(s.rig().window_discards(), 0u);
    } else {
      EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kStalePdo) << s.backend().error_message();
    }
    // Latched, with zero torque and brakes.
    for (int k = 0; k < 5; ++k) s.tick();
    EXPECT_EQ(s.supervisor().mode(), Mode::kFault);
    EXPECT_TRUE(s.rig().all_brakes_engaged());
  }
}

// ---- each option on the simulated drives ----------------------------------------------------

TEST(Cia402PlanOptions, VelocityFromPositionsFollowsTheTrueVelocity) {
  Cia402SimSession s;  // shipped: velocity actual not mapped
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  ASSERT_EQ(s.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 2.0, 0.0;
  double worst = 0.0, fastest = 0.0;
  for (int k = 0; k < 1000; ++k) {
    // The tick's reading: the position difference over the period that ended at it.
    s.run(1, push);
    const Eigen::Vector3d reported = s.supervisor().last_state().qd_active;
    const Eigen::Vector3d truth = s.rig().physics().true_qd_active();
    if (k > 10) worst = std::max(worst, (reported - truth).cwiseAbs().maxCoeff());
    fastest = std::max(fastest, truth.cwiseAbs().maxCoeff());
  }
  // One count per period is 2 pi / 819200 / 1 ms = 7.7e-3 rad/s; the mean over a period
  // differs from the end value by about |qdd| T / 2.
  EXPECT_GT(fastest, 0.05);
  EXPECT_LT(worst, 0.03);
  EXPECT_NE(s.supervisor().mode(), Mode::kFault) << s.backend().error_message();
}

TEST(Cia402PlanOptions, WristSamplesEveryNthSyncWithTheirAgeKnown) {
  Cia402Config c = Cia402Config::apollo();
  c.pdo.wrist_every_n_syncs = 3;
  Cia402SimSession s(c);
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  std::vector<int> seen(3, 0);
  for (int k = 0; k < 300; ++k) {
    s.tick();
    // Ages at the read: 0 for what answered the last SYNC.
    for (int j = 1; j <= 3; ++j) ASSERT_EQ(s.backend().sample_age_syncs(j), 0) << k;
    for (int j = 4; j <= 6; ++j) {
      const int age = s.backend().sample_age_syncs(j);
      ASSERT_GE(age, 0);
      ASSERT_LE(age, 2);
      ++seen[static_cast<std::size_t>(age)];
    }
  }
  for (int a = 0; a < 3; ++a) EXPECT_EQ(seen[static_cast<std::size_t>(a)], 300) << a;  // each age equally often
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked) << s.backend().error_message();
  // A staggered TPDO that stops: stale after n (max_pdo_age_syncs + 1) - 1 = 5 periods, a latched FAULT.
  s.rig().drive(0).drop_tpdos(-1);
  const long long ticks = s.ticks_until_fault(20);
  EXPECT_EQ(ticks, 3);  // TPDO1 of the same drive, every SYNC, goes stale first
  EXPECT_TRUE(contains(s.backend().error_message(), "node 1 (joint1): TPDO1")) << s.backend().error_message();
}

TEST(Cia402PlanOptions, TwoInterfacesOneCycle) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  s.run(1000);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked);
  // joint3's frames on can1 only, the SYNC on both, once per cycle.
  EXPECT_EQ(s.rig().drive(2).tpdos_sent() > 0, true);
  const double can1 = s.bus(1).statistics().mean_worst_bits;
  EXPECT_NEAR(can1, s.backend().config().bus_plan().buses[1].mean_worst_bits_per_period, 0.5);
  EXPECT_EQ(s.rig().syncs(), s.backend().syncs_sent());
  // Bus-off on the second interface alone: a FAULT naming it.
  s.bus(1).set_bus_off(true);
  EXPECT_EQ(s.ticks_until_fault(5), 1);
  EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kBusOff);
}

TEST(Cia402PlanOptions, TheSixteenBitRpdoRunsTheSameTrajectory) {
  Cia402Config tight = Cia402Config::apollo();
  tight.pdo.cyclic_controlword = false;
  Cia402SimSession a(tight), b;
  ASSERT_EQ(a.enable(), CommandStatus::kAccepted) << a.backend().error_message();
  ASSERT_EQ(b.enable(), CommandStatus::kAccepted);
  std::uint32_t map[8];
  ASSERT_EQ(a.rig().drive(0).rpdo_mapping(0, map), 1);
  EXPECT_EQ(map[0], 0x60710010u);
  ASSERT_EQ(a.rig().drive(0).rpdo_mapping(1, map), 2);
  EXPECT_EQ(map[0], 0x60400010u);
  MatrixX3dRowMajor push(1, 3);
  push << 0.0, 0.0, -5.0;
  const Trajectory ta = a.run(2000, push), tb = b.run(2000, push);
  EXPECT_EQ((ta.O_W - tb.O_W).cwiseAbs().maxCoeff(), 0.0);
  ASSERT_EQ(a.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  ASSERT_EQ(b.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  const Trajectory fa = a.run(1000, push), fb = b.run(1000, push);
  EXPECT_EQ((fa.O_W - fb.O_W).cwiseAbs().maxCoeff(), 0.0);
  // 20 bits less per drive per period at worst.
  EXPECT_NEAR(b.bus(0).statistics().mean_worst_bits - a.bus(0).statistics().mean_worst_bits, 2 * 20, 0.5);
  // Faults still reach the drives: on_error's disable operation travels in RPDO2.
  a.rig().inject_drive_fault(1, 0x2310);
  EXPECT_EQ(a.ticks_until_fault(5), 1);
  EXPECT_TRUE(a.rig().all_brakes_engaged());
}

}  // namespace
}  // namespace freewrist
