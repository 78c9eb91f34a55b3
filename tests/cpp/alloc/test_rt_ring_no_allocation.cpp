// The log ring of the real-time runner allocates nothing once constructed:
// pushes (also on a full ring, which drops) and pops.
#include <gtest/gtest.h>

#include "alloc/alloc_counter.hpp"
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

}  // namespace
}  // namespace freewrist
