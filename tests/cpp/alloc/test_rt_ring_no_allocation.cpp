// The log ring of the real-time runner allocates nothing once constructed:
// pushes (also on a full ring, which drops) and pops.
#include <gtest/gtest.h>

#include "alloc/alloc_counter.hpp"
#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/rt/rt_log.hpp"
#include "freewrist/rt/spsc_ring.hpp"

namespace freewrist {
namespace {

TEST(NoAllocation, RingPushPopAndDropsAllocateNothing) {
  SpscRing<RtLogRecord> ring(256);
  RtLogRecord record, out;
  testing::AllocationCounter counter;
  for (int k = 0; k < 10000; ++k) {
    record.t_s = k * 1e-3;
    ring.try_push(record);  // fills, then drops
    if (k % 3 == 0) ring.try_pop(out);
  }
  while (ring.try_pop(out)) {
  }
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_GT(ring.dropped(), 0u);
}

// What the loop does every log_decimation ticks: fill a record from the tick
// and the attached estimator's health (the MCAP log's estimator status).
TEST(NoAllocation, FillingARecordWithTheEstimatorsHealthAllocatesNothing) {
  BroydenEstimator estimator(paper_initial_J());
  estimator.update(Eigen::Vector3d(1e-3, 0.0, 0.0), Eigen::Vector3d(-2e-4, 0.0, 0.0));
  TickRecord tick;
  tick.O_W = Eigen::Vector3d(0.2, 0.0, -0.1);
  RtLogRecord record;
  testing::AllocationCounter counter;
  for (int k = 0; k < 1000; ++k) record.set(k * 1e-2, k * 1e-2, 5.0, 2.0, tick, k % 2 ? &estimator : nullptr);
  EXPECT_EQ(counter.allocations(), 0u);
  EXPECT_TRUE(record.has_estimator);  // the last one (k = 999) had it
  EXPECT_EQ(record.estimator.updates_applied, 1u);
  record.set(0.0, 0.0, 0.0, 0.0, tick, nullptr);
  EXPECT_FALSE(record.has_estimator);
}

}  // namespace
}  // namespace freewrist
