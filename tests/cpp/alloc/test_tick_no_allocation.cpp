// The 1 kHz tick allocates nothing: counted over 10,000 ticks in every mode.
#include <gtest/gtest.h>

#include <new>

#include <Eigen/Core>

#include "alloc/alloc_counter.hpp"
#include "freewrist/control/supervisor.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {
namespace {

TEST(NoAllocation, CounterSeesAllocations) {
  // The counter itself must be able to fail.
  testing::AllocationCounter counter;
  // Explicit calls: the compiler may elide a new-expression, never these.
  void* p = ::operator new(64);
  ::operator delete(p);
  EXPECT_EQ(counter.allocations(), 1u);
  Eigen::MatrixXd dynamic(7, 7);  // a dynamic Eigen matrix allocates
  dynamic.setZero();
  EXPECT_EQ(counter.allocations(), 2u);
}

TEST(NoAllocation, TenThousandTicksInEveryModeAllocateNothing) {
  SimBackend backend{SimBackendConfig{}};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  int k = 0;
  const auto run = [&](int ticks) {
    for (int i = 0; i < ticks; ++i) supervisor.tick(++k * 1e-3);
  };
  run(10);  // warm-up outside the count

  testing::AllocationCounter counter;
  run(2500);  // LOCKED
  backend.set_external_wrist_force(Eigen::Vector3d(0.0, 0.0, 5.0));
  run(2500);  // LOCKED, pushed
  ASSERT_EQ(supervisor.request_mode(Mode::kFree), CommandStatus::kAccepted);
  run(2500);  // FREE, pushed
  backend.set_external_wrist_force(Eigen::Vector3d::Zero());
  ASSERT_EQ(supervisor.request_mode(Mode::kAdjustment), CommandStatus::kAccepted);
  ASSERT_EQ(supervisor.set_wrist_goal(supervisor.last_tick().O_W + Eigen::Vector3d(0.0, 0.01, 0.0)),
            CommandStatus::kAccepted);
  run(2500);  // ADJUSTMENT
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(supervisor.tick_count(), 10010u);
  EXPECT_NE(supervisor.mode(), Mode::kFault);
}

TEST(NoAllocation, FaultPathAllocatesNothing) {
  SimBackend backend{SimBackendConfig{}};
  Supervisor supervisor(backend, ApolloModel{}, ControllerConfig{});
  ASSERT_EQ(supervisor.enable(0.0), CommandStatus::kAccepted);
  supervisor.tick(1e-3);
  testing::AllocationCounter counter;
  supervisor.tick(0.5e-3);  // time going backwards: a latched fault
  for (int k = 2; k < 1000; ++k) supervisor.tick(k * 1e-3);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_EQ(supervisor.mode(), Mode::kFault);
}

}  // namespace
}  // namespace freewrist
