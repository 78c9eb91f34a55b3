// The lock-free SPSC ring: capacity rules, FIFO order across wrap-around, a
// full ring drops (counted) without blocking, and two threads hammering it
// never see a torn, duplicated, reordered or lost record.
#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>

#include "freewrist/rt/spsc_ring.hpp"

namespace freewrist {
namespace {

TEST(SpscRing, CapacityMustBeAPowerOfTwo) {
  for (std::size_t bad : {0u, 1u, 3u, 6u, 1000u}) EXPECT_THROW(SpscRing<int>{bad}, ConfigError) << bad;
  for (std::size_t good : {2u, 4u, 1024u}) EXPECT_EQ(SpscRing<int>{good}.capacity(), good);
}

TEST(SpscRing, FifoOrderAcrossManyWrapArounds) {
  SpscRing<int> ring(8);
  int next_in = 0, next_out = 0;
  for (int round = 0; round < 1000; ++round) {
    const int burst = 1 + round % 8;
    for (int i = 0; i < burst; ++i) ASSERT_TRUE(ring.try_push(next_in++));
    EXPECT_EQ(ring.size(), static_cast<std::size_t>(burst));
    int value = -1;
    for (int i = 0; i < burst; ++i) {
      ASSERT_TRUE(ring.try_pop(value));
      EXPECT_EQ(value, next_out++);
    }
    EXPECT_FALSE(ring.try_pop(value));
    EXPECT_TRUE(ring.empty());
  }
  EXPECT_EQ(ring.dropped(), 0u);
  EXPECT_EQ(ring.pushed(), ring.popped());
}

TEST(SpscRing, AFullRingDropsAndCountsWithoutBlocking) {
  SpscRing<int> ring(4);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.try_push(i));
  EXPECT_FALSE(ring.try_push(99));
  EXPECT_FALSE(ring.try_push(100));
  EXPECT_EQ(ring.dropped(), 2u);
  EXPECT_EQ(ring.pushed(), 4u);
  int value = -1;
  ASSERT_TRUE(ring.try_pop(value));
  EXPECT_EQ(value, 0);
  EXPECT_TRUE(ring.try_push(4));  // one slot freed
  for (int expected = 1; expected <= 4; ++expected) {
    ASSERT_TRUE(ring.try_pop(value));
    EXPECT_EQ(value, expected);
  }
  EXPECT_EQ(ring.dropped(), 2u);
}

// A record whose fields all carry the same sequence number: a torn copy shows.
struct Record {
  std::uint64_t sequence = 0;
  std::array<double, 15> payload{};
};

TEST(SpscRing, TwoThreadsNeverTearLoseOrReorderRecords) {
  SpscRing<Record> ring(64);  // small: the producer outruns the consumer and drops
  constexpr std::uint64_t kRecords = 400000;
  std::atomic<bool> done{false};
  std::uint64_t received = 0, torn = 0, out_of_order = 0;
  std::thread consumer([&] {
    Record r;
    std::uint64_t last = 0;
    bool first = true;
    for (;;) {
      if (ring.try_pop(r)) {
        for (double v : r.payload)
          if (v != static_cast<double>(r.sequence)) ++torn;
        if (!first && r.sequence <= last) ++out_of_order;
        last = r.sequence;
        first = false;
        ++received;
      } else if (done.load(std::memory_order_acquire) && ring.empty()) {
        break;
      }
    }
  });
  std::uint64_t accepted = 0;
  for (std::uint64_t k = 1; k <= kRecords; ++k) {
    Record r;
    r.sequence = k;
    r.payload.fill(static_cast<double>(k));
    if (ring.try_push(r)) ++accepted;
  }
  done.store(true, std::memory_order_release);
  consumer.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(out_of_order, 0u);
  EXPECT_EQ(received, accepted);
  EXPECT_EQ(accepted + ring.dropped(), kRecords);
  EXPECT_EQ(ring.popped(), accepted);
}

TEST(SpscRing, EveryRecordCrossesBetweenThreadsWhenTheProducerRetries) {
  // The producer retries a full ring, so all records pass through the ring
  // while both threads run: each must arrive once, whole, in order.
  SpscRing<Record> ring(64);
  constexpr std::uint64_t kRecords = 200000;
  std::uint64_t received = 0, torn = 0, not_next = 0;
  std::thread consumer([&] {
    Record r;
    std::uint64_t last = 0;
    while (received < kRecords) {
      if (!ring.try_pop(r)) {
        std::this_thread::yield();
        continue;
      }
      for (double v : r.payload)
        if (v != static_cast<double>(r.sequence)) ++torn;
      if (r.sequence != last + 1) ++not_next;
      last = r.sequence;
      ++received;
    }
  });
  std::uint64_t full = 0;
  for (std::uint64_t k = 1; k <= kRecords; ++k) {
    Record r;
    r.sequence = k;
    r.payload.fill(static_cast<double>(k));
    while (!ring.try_push(r)) {
      ++full;
      std::this_thread::yield();
    }
  }
  consumer.join();
  EXPECT_EQ(received, kRecords);
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(not_next, 0u);  // none lost, duplicated or reordered
  EXPECT_EQ(ring.popped(), kRecords);
  EXPECT_EQ(ring.dropped(), full);  // a refused push is counted, and only that
  EXPECT_TRUE(ring.empty());
}

}  // namespace
}  // namespace freewrist
