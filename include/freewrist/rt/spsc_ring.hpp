// A bounded lock-free single-producer single-consumer ring buffer: how data
// leaves the real-time loop (log records, events) for a thread that is not
// real-time.
//
//   - Preallocated: the slots are allocated once, in the constructor (the
//     capacity is a power of two, so an index is a mask, not a division).
//   - The producer never blocks and never waits: try_push() on a full ring
//     returns false at once and counts the record as dropped.
//   - No lock, no allocation, no system call in try_push() / try_pop(); the
//     two indices are std::atomic (always lock-free, checked at compile time),
//     published with release and read with acquire: a slot is written before
//     the producer's release of head_ and read after the consumer's acquire of
//     it, and reused only after the consumer's release of tail_.
//   - Exactly one producer thread and one consumer thread (any two threads,
//     each side used by one of them only).
//
// The indices count pushes and pops since construction (64 bits: they do not
// wrap in practice); the slot of index i is i & (capacity - 1). Each side
// keeps a cached copy of the other side's index so that the common case
// touches one shared cache line only.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <type_traits>

#include "freewrist/config_error.hpp"

namespace freewrist {

template <typename T>
class SpscRing {
  // T's copy assignment must not throw or allocate (plain data, fixed-size
  // Eigen types: Eigen does not declare theirs noexcept, hence no stronger check).
  static_assert(std::is_copy_assignable<T>::value, "records are copied in and out");
  static_assert(std::is_default_constructible<T>::value, "slots are default-constructed once");
  static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the indices must be lock-free atomics");

 public:
  /// capacity: a power of two >= 2 (ConfigError otherwise). Allocates the slots.
  explicit SpscRing(std::size_t capacity) : capacity_(checked(capacity)), mask_(capacity - 1), slots_(new T[capacity]) {}

  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  std::size_t capacity() const noexcept { return capacity_; }

  // ---- producer side -------------------------------------------------------------
  /// Copies value into the ring; false (and one more dropped()) when it is full.
  bool try_push(const T& value) noexcept {
    const std::uint64_t head = head_.load(std::memory_order_relaxed);  // only this thread writes it
    if (head - tail_cache_ >= capacity_) {
      tail_cache_ = tail_.load(std::memory_order_acquire);
      if (head - tail_cache_ >= capacity_) {
        dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[head & mask_] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }
  /// Records try_push() could not store (the ring was full). Readable from any thread.
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  /// Records pushed so far. Readable from any thread.
  std::uint64_t pushed() const noexcept { return head_.load(std::memory_order_acquire); }

  // ---- consumer side -------------------------------------------------------------
  /// Moves the oldest record into out; false when the ring is empty.
  bool try_pop(T& out) noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_relaxed);  // only this thread writes it
    if (tail == head_cache_) {
      head_cache_ = head_.load(std::memory_order_acquire);
      if (tail == head_cache_) return false;
    }
    out = slots_[tail & mask_];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }
  /// Records popped so far. Readable from any thread.
  std::uint64_t popped() const noexcept { return tail_.load(std::memory_order_acquire); }

  /// Records waiting (exact when both sides are idle; a snapshot otherwise).
  std::size_t size() const noexcept {
    const std::uint64_t tail = tail_.load(std::memory_order_acquire);
    const std::uint64_t head = head_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(head - tail);
  }
  bool empty() const noexcept { return size() == 0; }

 private:
  static std::size_t checked(std::size_t capacity) {
    if (capacity < 2 || (capacity & (capacity - 1)) != 0)
      throw ConfigError("SpscRing.capacity: must be a power of two >= 2 (got " + std::to_string(capacity) + ")");
    return capacity;
  }

  // Separate cache lines for what each side writes (no false sharing).
  static constexpr std::size_t kLine = 64;
  const std::size_t capacity_;
  const std::uint64_t mask_;
  std::unique_ptr<T[]> slots_;
  alignas(kLine) std::atomic<std::uint64_t> head_{0};  // written by the producer
  std::atomic<std::uint64_t> dropped_{0};              // written by the producer
  std::uint64_t tail_cache_ = 0;                       // the producer's copy of tail_
  alignas(kLine) std::atomic<std::uint64_t> tail_{0};  // written by the consumer
  std::uint64_t head_cache_ = 0;                       // the consumer's copy of head_
};

}  // namespace freewrist
