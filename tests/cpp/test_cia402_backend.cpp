// Cia402Backend against the simulated drives: the SDO configuration it
// leaves in the drives, the CiA 402 lifecycle, and every injected fault
// reaching the supervisor's FAULT within a stated number of ticks, brakes on.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "freewrist/sim/cia402_session.hpp"

namespace freewrist {
namespace {

using canopen::DriveState;
namespace od = canopen::od;

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

/// Apollo's drives on one bus, as a lab bench would wire them: at 1 kHz a
/// period with a brake change would not fit (the shipped plan needs two
/// buses), so 2 ms here.
Cia402Config one_bus() {
  Cia402Config c = Cia402Config::apollo();
  c.second_interface.clear();
  c.drives[2].bus = 0;
  c.sync_period_us = 2000;
  return c;
}

TEST(Cia402Lifecycle, ConfigureLeavesTheDrivesInCstWithTheMappedPdos) {
  Cia402SimSession s;
  Cia402Backend& backend = s.backend();
  ASSERT_EQ(backend.configure(), HalStatus::kOk) << backend.error_message();
  for (int i = 0; i < 3; ++i) {
    SimulatedCia402Drive& d = s.rig().drive(i);
    EXPECT_EQ(d.nmt_state(), canopen::NmtState::kOperational);
    EXPECT_EQ(d.mode_of_operation(), canopen::kModeCyclicSynchronousTorque);
    EXPECT_EQ(d.rated_torque_mnm(), s.backend().config().drives[i].rated_torque_mnm);
    EXPECT_EQ(d.max_torque_permille(), 1000);
    EXPECT_EQ(d.sync_period_us(), 1000u);
    EXPECT_EQ(d.producer_heartbeat_ms(), 20);
    EXPECT_EQ(d.consumer_heartbeat(), (127u << 16) | 100u);
    EXPECT_EQ(d.state(), DriveState::kSwitchOnDisabled);
    EXPECT_TRUE(d.brake_engaged());
    std::uint32_t map[8];
    ASSERT_EQ(d.rpdo_mapping(0, map), 2);
    EXPECT_EQ(map[0], 0x60400010u);
    EXPECT_EQ(map[1], 0x60710010u);
    ASSERT_EQ(d.rpdo_mapping(1, map), 1);
    EXPECT_EQ(map[0], 0x60FE0120u);
    ASSERT_EQ(d.tpdo_mapping(0, map), 3);
    EXPECT_EQ(map[0], 0x60410010u);
    EXPECT_EQ(map[1], 0x60640020u);
    EXPECT_EQ(map[2], 0x60770010u);
    // The shipped plan: velocity actual not mapped, the wrist encoder every 2nd
    // SYNC, staggered on each bus (joint1 and joint3 first, joint2 second).
    ASSERT_EQ(d.tpdo_mapping(1, map), 1);
    EXPECT_EQ(map[0], 0x60E40120u);
    EXPECT_EQ(d.tpdo_transmission(0), 1);
    EXPECT_EQ(d.tpdo_transmission(1), 2);
    EXPECT_EQ(d.tpdo_sync_start(1), i == 1 ? 2 : 1);
    EXPECT_EQ(d.sync_counter_overflow(), 2);
    EXPECT_EQ(d.sync_window_us(), 800u);
    EXPECT_EQ(d.sdo_aborts(), 0u);
  }
  // Readable when inactive: each read takes the TPDOs and sends the next SYNC.
  JointState state;
  const std::uint64_t syncs = backend.syncs_sent();
  ASSERT_EQ(backend.read(0.001, state), HalStatus::kOk);
  EXPECT_EQ(backend.syncs_sent(), syncs + 1);
  EXPECT_TRUE(state.brakes_engaged);
  EXPECT_EQ(backend.write(0.001, JointCommand{}), HalStatus::kNotReady);

  ASSERT_EQ(backend.activate(), HalStatus::kOk) << backend.error_message();
  for (int i = 0; i < 3; ++i) EXPECT_EQ(s.rig().drive(i).state(), DriveState::kOperationEnabled);
  EXPECT_TRUE(s.rig().all_brakes_engaged());  // enabling does not release the brakes
  ASSERT_EQ(backend.set_brakes(false), HalStatus::kOk);
  EXPECT_FALSE(s.rig().physics().brakes_engaged());
  JointCommand command;
  command.tau_active << 1.234, -5.0, 30.0;
  ASSERT_EQ(backend.write(0.002, command), HalStatus::kOk);
  // N m -> per mille of rated torque, rounded; the drive's 0x6072 and the backend both clamp.
  EXPECT_EQ(s.rig().drive(0).output_permille(), 123);
  EXPECT_EQ(s.rig().drive(1).output_permille(), -250);
  EXPECT_EQ(s.rig().drive(2).output_permille(), 1000);
  EXPECT_NEAR(s.rig().applied_torque()(0), 1.23, 1e-12);
  ASSERT_EQ(backend.read(0.003, state), HalStatus::kOk);
  EXPECT_NEAR(state.tau_active(1), -5.0, 1e-12);  // torque actual, back in N m

  ASSERT_EQ(backend.deactivate(), HalStatus::kOk) << backend.error_message();
  for (int i = 0; i < 3; ++i) EXPECT_EQ(s.rig().drive(i).state(), DriveState::kSwitchedOn);
  EXPECT_TRUE(s.rig().all_brakes_engaged());
  EXPECT_TRUE(s.rig().physics().brakes_engaged());
  EXPECT_EQ(s.rig().applied_torque(), Eigen::Vector3d::Zero());
  ASSERT_EQ(backend.read(0.004, state), HalStatus::kOk);
  EXPECT_TRUE(state.brakes_engaged);
}

TEST(Cia402Lifecycle, EachTransitionHasItsTimeout) {
  {
    Cia402SimSession s;
    s.rig().drive(2).set_enable_delay_syncs(20);  // 20 ms power stage: within the 100 ms
    EXPECT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  }
  Cia402SimSession s;
  s.rig().drive(2).set_enable_delay_syncs(500);
  EXPECT_EQ(s.enable(), CommandStatus::kBackendError);
  EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kStateMachine);
  EXPECT_TRUE(contains(s.backend().error_message(),
                       "node 3 (joint3): 'enable operation' did not reach operation enabled within 100 ms "
                       "(statusword 0x0233: switched on)"))
      << s.backend().error_message();
  EXPECT_TRUE(s.rig().all_brakes_engaged());
}

TEST(Cia402Lifecycle, ConfigurationFailuresNameTheNodeAndTheReason) {
  // A node that is not on the bus: no boot-up.
  {
    Cia402Config wrong = one_bus();
    wrong.drives[1].node_id = 9;
    InProcessCanBus bus;
    SimulatedDriveRig rig(bus, one_bus());
    Cia402Backend backend(wrong, bus.add_port());
    EXPECT_EQ(backend.configure(), HalStatus::kError);
    EXPECT_EQ(backend.fault().kind, Cia402FaultKind::kBoot);
    EXPECT_TRUE(contains(backend.error_message(), "node 9 (joint2): no boot-up message within 1000 ms"))
        << backend.error_message();
  }
  // The drive has no auxiliary encoder input: its SDO server aborts the mapping.
  {
    Cia402Config rig_config = one_bus();
    rig_config.sync_period_us = 2000;
    rig_config.wrist[0].source = WristEncoderSource::kCia406;
    rig_config.wrist[0].node_id = 0x10;
    Cia402Config backend_config = one_bus();
    backend_config.sync_period_us = 2000;
    InProcessCanBus bus;
    SimulatedDriveRig rig(bus, rig_config);
    Cia402Backend backend(backend_config, bus.add_port());
    EXPECT_EQ(backend.configure(), HalStatus::kError);
    EXPECT_EQ(backend.fault().kind, Cia402FaultKind::kSdo);
    EXPECT_EQ(backend.fault().sdo_abort_code, canopen::kAbortNoObject);
    EXPECT_TRUE(contains(backend.error_message(),
                         "node 1 (joint1): SDO abort 0x06020000 on 0x1A01:00: object does not exist in the object "
                         "dictionary"))
        << backend.error_message();
  }
  // A CiA 406 encoder whose resolution is not the configured one.
  {
    Cia402Config rig_config = one_bus();
    rig_config.sync_period_us = 2000;
    rig_config.wrist[1].source = WristEncoderSource::kCia406;
    rig_config.wrist[1].node_id = 0x11;
    Cia402Config backend_config = rig_config;
    backend_config.wrist[1].counts_per_rev = 65536;
    InProcessCanBus bus;
    SimulatedDriveRig rig(bus, rig_config);
    Cia402Backend backend(backend_config, bus.add_port());
    EXPECT_EQ(backend.configure(), HalStatus::kError);
    EXPECT_TRUE(contains(backend.error_message(),
                         "node 17 (joint5): the encoder counts 131072 per revolution, the configuration says 65536"))
        << backend.error_message();
  }
}

TEST(Cia402Lifecycle, NonFiniteTorqueIsRefused) {
  Cia402SimSession s;
  ASSERT_EQ(s.backend().configure(), HalStatus::kOk);
  ASSERT_EQ(s.backend().activate(), HalStatus::kOk);
  JointCommand nan;
  nan.tau_active << 0.0, std::numeric_limits<double>::quiet_NaN(), 0.0;
  EXPECT_EQ(s.backend().write(0.001, nan), HalStatus::kError);
  EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kBadCommand);
  EXPECT_EQ(s.rig().applied_torque(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(s.rig().all_brakes_engaged());
}

// ---- every injected fault reaches FAULT, with brakes on ------------------------------------

struct InjectedFault {
  const char* name;
  void (*inject)(SimulatedDriveRig&);
  void (*heal)(SimulatedDriveRig&);
  Cia402FaultKind kind;
  int max_ticks;          // stated latency: FAULT at the latest this many ticks after the injection
  int min_ticks;
  const char* message;    // part of the backend's message
};

// Latencies (1 kHz ticks, Apollo configuration), counted from the injection
// between two ticks; tick 1 is the next tick:
//  EMCY:             1  (the EMCY is in the queue the next read drains)
//  statusword only:  2  (the TPDO sampled after the fault answers the next tick's SYNC)
//  bus-off:          1  (the next receive reports it)
//  lost TPDOs:       max_pdo_age_syncs + 2 = 3 (tick 1 still reads the TPDOs sent before
//                    the injection; tick 2 holds data 1 period old; tick 3: 2 > 1)
//  late TPDOs (5):   the same 3: a TPDO that is not there in time is stale
//  node reset:       1  (its boot-up message)
//  lost heartbeat:   consumer_timeout_ms / SYNC period + 2 - (SYNCs since the last heartbeat
//                    was produced, 0..19): 33 to 52. The +2: the heartbeat produced at a
//                    tick's SYNC is received (and stamped) by the next read, and the age
//                    must exceed the timeout.
const InjectedFault kFaults[] = {
    {"drive_fault_emcy", [](SimulatedDriveRig& r) { r.inject_drive_fault(1, 0x2310); },
     [](SimulatedDriveRig&) {}, Cia402FaultKind::kEmergency, 1, 1,
     "node 2 (joint2): EMCY 0x2310 continuous over-current (error register 0x03: generic, current)"},
    {"drive_fault_statusword", [](SimulatedDriveRig& r) { r.inject_drive_fault(0, 0x4310, false, false); },
     [](SimulatedDriveRig&) {}, Cia402FaultKind::kDriveFault, 2, 2,
     "node 1 (joint1): statusword 0x0218 reports a fault (fault)"},
    {"bus_off", [](SimulatedDriveRig& r) { r.set_bus_off(true); }, [](SimulatedDriveRig& r) { r.set_bus_off(false); },
     Cia402FaultKind::kBusOff, 1, 1, "CAN bus-off on in-process"},
    {"lost_tpdos", [](SimulatedDriveRig& r) { r.drive(2).drop_tpdos(-1); },
     [](SimulatedDriveRig& r) { r.drive(2).drop_tpdos(0); }, Cia402FaultKind::kStalePdo, 3, 3,
     "node 3 (joint3): TPDO1 is 2 SYNC periods old (at most 1: max_pdo_age_syncs 1)"},
    {"late_tpdos", [](SimulatedDriveRig& r) { r.drive(0).delay_tpdos(5); },
     [](SimulatedDriveRig& r) { r.drive(0).delay_tpdos(0); }, Cia402FaultKind::kStalePdo, 3, 3,
     "node 1 (joint1): TPDO1 is 2 SYNC periods old"},
    {"node_reset", [](SimulatedDriveRig& r) { r.drive(1).receive(canopen::nmt_frame(canopen::NmtCommand::kResetNode, 2)); },
     [](SimulatedDriveRig&) {}, Cia402FaultKind::kNodeState, 1, 1,
     "node 2 (joint2): NMT state boot-up instead of operational"},
    {"lost_heartbeat", [](SimulatedDriveRig& r) { r.drive(2).set_heartbeat_enabled(false); },
     [](SimulatedDriveRig& r) { r.drive(2).set_heartbeat_enabled(true); }, Cia402FaultKind::kHeartbeatLost, 52, 33,
     "node 3 (joint3): no heartbeat for 51 SYNC periods (consumer timeout 50 ms)"},
};

class Cia402Faults : public ::testing::TestWithParam<InjectedFault> {};

TEST_P(Cia402Faults, ReachFaultWithinTheStatedTicksBrakesOnThenRecover) {
  const InjectedFault& f = GetParam();
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  s.run(37);  // some time in LOCKED, off the heartbeat phase
  ASSERT_EQ(s.supervisor().mode(), Mode::kLocked);
  ASSERT_FALSE(s.rig().physics().brakes_engaged());
  f.inject(s.rig());
  const long long ticks = s.ticks_until_fault(200);
  ASSERT_GT(ticks, 0) << "no FAULT";
  EXPECT_LE(ticks, f.max_ticks);
  EXPECT_GE(ticks, f.min_ticks);
  RecordProperty(std::string("ticks_to_fault"), std::to_string(ticks));
  EXPECT_EQ(s.supervisor().mode(), Mode::kFault);
  EXPECT_EQ(s.supervisor().fault_cause(), FaultCause::kBackendReadError);
  EXPECT_EQ(s.backend().lifecycle_state(), LifecycleState::kError);
  EXPECT_EQ(s.backend().fault().kind, f.kind) << s.backend().error_message();
  EXPECT_TRUE(contains(s.backend().error_message(), f.message)) << s.backend().error_message();
  EXPECT_EQ(s.supervisor().last_tick().tau_command, Eigen::Vector3d::Zero());
  if (f.kind == Cia402FaultKind::kBusOff) {
    // Nothing reaches the drives: their heartbeat consumers (0x1016, 100 ms)
    // stop and brake them on their own.
    EXPECT_FALSE(s.rig().all_brakes_engaged());
    const long long limit = s.backend().config().drive_consumer_timeout_ms + 1;
    long long k = 0;
    while (!s.rig().all_brakes_engaged() && k < 2 * limit) {
      s.tick();
      ++k;
    }
    EXPECT_LE(k, limit);
    EXPECT_GT(k, limit - s.backend().config().master_producer_ms - 2);
    RecordProperty("ticks_to_drive_brakes", std::to_string(k));
    for (int i = 0; i < 3; ++i) EXPECT_EQ(s.rig().drive(i).state(), DriveState::kFault);
  } else {
    // The backend's on_error reached the drives in the FAULT tick.
    EXPECT_TRUE(s.rig().all_brakes_engaged());
    EXPECT_EQ(s.rig().applied_torque(), Eigen::Vector3d::Zero());
  }
  EXPECT_TRUE(s.rig().physics().brakes_engaged());
  // Latched: more ticks, still FAULT.
  s.run(20);
  EXPECT_EQ(s.supervisor().mode(), Mode::kFault);
  // Heal the cause, recover (reconfigure, fault reset), enable, run.
  f.heal(s.rig());
  ASSERT_EQ(s.recover(), CommandStatus::kAccepted) << s.backend().error_message();
  EXPECT_EQ(s.supervisor().mode(), Mode::kDisabled);
  EXPECT_EQ(s.backend().fault().kind, Cia402FaultKind::kNone);
  s.run(10);  // DISABLED: monitored, SYNC from the reads
  EXPECT_EQ(s.supervisor().mode(), Mode::kDisabled);
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  const Trajectory tr = s.run(500);
  EXPECT_TRUE((tr.mode.array() == static_cast<int>(Mode::kLocked)).all()) << s.backend().error_message();
}

INSTANTIATE_TEST_SUITE_P(EveryInjection, Cia402Faults, ::testing::ValuesIn(kFaults),
                         [](const ::testing::TestParamInfo<InjectedFault>& p) { return std::string(p.param.name); });

TEST(Cia402FaultLatency, LostHeartbeatOverEveryPhaseOfTheProducer) {
  // Injected at each of the 20 ticks of a producer period (20 ms): the latency
  // spans exactly [timeout + 2 - 19, timeout + 2] = [33, 52] ticks.
  long long lo = 1000, hi = 0;
  for (int phase = 0; phase < 20; ++phase) {
    Cia402SimSession s;
    ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
    s.run(40 + phase);
    s.rig().drive(0).set_heartbeat_enabled(false);
    const long long ticks = s.ticks_until_fault(200);
    ASSERT_GT(ticks, 0);
    lo = std::min(lo, ticks);
    hi = std::max(hi, ticks);
  }
  EXPECT_EQ(lo, 33);
  EXPECT_EQ(hi, 52);
  EXPECT_EQ(hi - lo, 19);  // one producer period of spread
  RecordProperty("heartbeat_latency_min_ticks", std::to_string(lo));
  RecordProperty("heartbeat_latency_max_ticks", std::to_string(hi));
}

TEST(Cia402FaultTolerance, WithinMaxPdoAgeNothingFaults) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  s.rig().drive(0).drop_tpdos(1);  // one lost cycle: the held data is 1 period old at most
  s.run(50);
  s.rig().drive(1).delay_tpdos(1);  // one period late, then a steady stream
  s.run(500);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked) << s.backend().error_message();
  s.rig().drive(1).delay_tpdos(0);
  s.run(10);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked) << s.backend().error_message();
  // One more lost cycle than allowed faults.
  s.rig().drive(2).drop_tpdos(2);
  EXPECT_EQ(s.ticks_until_fault(10), 3);
}

TEST(Cia402FaultRecovery, APersistentDriveFaultKeepsRecoverFailing) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  s.rig().inject_drive_fault(2, 0x7121, true);  // motor blocked, and it stays
  EXPECT_EQ(s.ticks_until_fault(5), 1);
  EXPECT_TRUE(contains(s.backend().error_message(), "EMCY 0x7121 motor blocked")) << s.backend().error_message();
  EXPECT_EQ(s.recover(), CommandStatus::kBackendError);
  EXPECT_EQ(s.supervisor().mode(), Mode::kFault);
  EXPECT_TRUE(contains(s.backend().error_message(), "'fault reset' did not reach switch on disabled"))
      << s.backend().error_message();
  s.rig().drive(2).clear_fault_cause();
  ASSERT_EQ(s.recover(), CommandStatus::kAccepted) << s.backend().error_message();
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted) << s.backend().error_message();
  s.run(100);
  EXPECT_EQ(s.supervisor().mode(), Mode::kLocked);
}

TEST(Cia402FaultRecovery, ADisabledSupervisorKeepsMonitoring) {
  Cia402SimSession s;
  ASSERT_EQ(s.enable(), CommandStatus::kAccepted);
  ASSERT_EQ(s.supervisor().disable(), CommandStatus::kAccepted);
  EXPECT_EQ(s.backend().lifecycle_state(), LifecycleState::kInactive);
  EXPECT_TRUE(s.rig().all_brakes_engaged());
  const std::uint64_t syncs = s.backend().syncs_sent();
  s.run(100);
  EXPECT_EQ(s.backend().syncs_sent(), syncs + 100);  // the reads keep the SYNC going
  EXPECT_EQ(s.backend().lifecycle_state(), LifecycleState::kInactive) << s.backend().error_message();
  s.rig().inject_drive_fault(0, 0x3210);
  s.run(2);
  EXPECT_EQ(s.backend().lifecycle_state(), LifecycleState::kError);
  EXPECT_TRUE(contains(s.backend().error_message(), "EMCY 0x3210 DC link over-voltage")) << s.backend().error_message();
}

}  // namespace
}  // namespace freewrist
