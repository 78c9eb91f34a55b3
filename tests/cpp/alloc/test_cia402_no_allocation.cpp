// The CiA 402 cycle allocates nothing: read/write (and set_brakes) of
// Cia402Backend through the in-process transport, with the simulated drives
// and the arm physics answering inside the same calls, in every mode, and
// on the fault path (EMCY decoding and message formatting included).
#include <gtest/gtest.h>

#include "alloc/alloc_counter.hpp"
#include "freewrist/sim/cia402_session.hpp"

namespace freewrist {
namespace {

TEST(Cia402NoAllocation, BackendCycleAllocatesNothing) {
  Cia402SimSession session;
  Cia402Backend& backend = session.backend();
  ASSERT_EQ(backend.configure(), HalStatus::kOk) << backend.error_message();
  ASSERT_EQ(backend.activate(), HalStatus::kOk) << backend.error_message();
  JointState state;
  JointCommand command;
  command.tau_active << 0.1, 3.7, -0.2;
  ASSERT_EQ(backend.read(0.0, state), HalStatus::kOk);
  ASSERT_EQ(backend.write(0.0, command), HalStatus::kOk);

  testing::AllocationCounter counter;
  for (int k = 1; k <= 5000; ++k) {
    if (backend.read(k * 1e-3, state) != HalStatus::kOk) break;
    if (k == 10) backend.set_brakes(false);
    if (k == 4000) backend.set_brakes(true);
    command.tau_active(1) = 3.7 + 0.001 * (k % 17);
    if (backend.write(k * 1e-3, command) != HalStatus::kOk) break;
    session.rig().finish_period();
  }
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(backend.lifecycle_state(), LifecycleState::kActive) << backend.error_message();
  EXPECT_EQ(state.sequence, 5001u);
}

TEST(Cia402NoAllocation, SupervisorTicksInEveryModeAndTheFaultPathAllocateNothing) {
  Cia402SimSession session;
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted) << session.backend().error_message();
  for (int k = 0; k < 10; ++k) session.tick();  // warm-up outside the count

  testing::AllocationCounter counter;
  for (int k = 0; k < 2000; ++k) session.tick();  // LOCKED
  session.rig().physics().set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, 5.0));
  for (int k = 0; k < 2000; ++k) session.tick();  // LOCKED, pushed
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  session.rig().physics().set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, 0.5));
  for (int k = 0; k < 2000; ++k) session.tick();  // FREE, gently pushed (5 N would throw the arm into the wrist's singularity: a FAULT)
  session.rig().physics().set_external_wrist_force(Eigen::Vector3d::Zero());
  ASSERT_EQ(session.supervisor().request_mode(Mode::kAdjustment), CommandStatus::kAccepted);
  ASSERT_EQ(session.supervisor().set_wrist_goal(session.supervisor().last_tick().O_W + Eigen::Vector3d(0.0, 0.01, 0.0)),
            CommandStatus::kAccepted);
  for (int k = 0; k < 2000; ++k) session.tick();  // ADJUSTMENT
  EXPECT_NE(session.supervisor().mode(), Mode::kFault) << session.backend().error_message();
  // Faults: an EMCY decoded and formatted, the backend's on_error, FAULT ticks.
  session.rig().inject_drive_fault(1, 0x2310);
  for (int k = 0; k < 200; ++k) session.tick();
  EXPECT_EQ(session.supervisor().mode(), Mode::kFault);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_STRNE(session.backend().error_message(), "");
}

TEST(Cia402NoAllocation, StaleAndHeartbeatSupervisionAllocateNothing) {
  Cia402SimSession session;
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted);
  for (int k = 0; k < 10; ++k) session.tick();
  testing::AllocationCounter counter;
  session.rig().drive(0).delay_tpdos(1);  // tolerated lateness (max_pdo_age_syncs 1)
  for (int k = 0; k < 300; ++k) session.tick();
  session.rig().drive(2).set_heartbeat_enabled(false);  // then a lost heartbeat
  for (int k = 0; k < 300; ++k) session.tick();
  EXPECT_EQ(session.supervisor().mode(), Mode::kFault);
  EXPECT_EQ(session.backend().fault().kind, Cia402FaultKind::kHeartbeatLost);
  EXPECT_EQ(counter.allocations(), 0u);
}

TEST(Cia402NoAllocation, EveryPlanOptionAndTheBitCountingBusAllocateNothing) {
  // The shipped plan (two buses, velocity from positions, staggered wrist
  // TPDOs, the bits counted) is what the tests above run; here the 16-bit
  // RPDO1, the wrist every 3rd SYNC, error frames, and an overload that
  // drops TPDOs out of their window down to the latched FAULT.
  Cia402Config config = Cia402Config::apollo();
  config.pdo.cyclic_controlword = false;
  config.pdo.wrist_every_n_syncs = 3;
  Cia402SimSession session(config);
  ASSERT_EQ(session.enable(), CommandStatus::kAccepted) << session.backend().error_message();
  for (int k = 0; k < 10; ++k) session.tick();
  testing::AllocationCounter counter;
  session.bus(0).set_error_frames_per_period(1);
  for (int k = 0; k < 3000; ++k) session.tick();
  ASSERT_EQ(session.supervisor().request_mode(Mode::kFree), CommandStatus::kAccepted);
  for (int k = 0; k < 1000; ++k) session.tick();
  EXPECT_NE(session.supervisor().mode(), Mode::kFault) << session.backend().error_message();
  session.rig().inject_foreign_frames(0, 6);
  for (int k = 0; k < 50; ++k) session.tick();
  EXPECT_EQ(session.supervisor().mode(), Mode::kFault);
  EXPECT_GT(session.rig().window_discards(), 0u);
  EXPECT_GT(session.bus(0).statistics().late_frames, 0u);
  EXPECT_EQ(counter.allocations(), 0u);
}

}  // namespace
}  // namespace freewrist
