// The flight recorder: the last N ticks (state, command, J, mode) in a
// preallocated ring, frozen into a dump when a FAULT latches, so the moments
// before a fault are never lost. push() and freeze() allocate nothing; the
// owner of the loop writes the dump out afterwards (no I/O on the 1 kHz path).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "freewrist/control/tick_record.hpp"

namespace freewrist {

class FlightRecorder {
 public:
  /// Allocates both buffers (configuration time). capacity >= 1.
  explicit FlightRecorder(std::size_t capacity = 2000);

  void push(const TickRecord& record) noexcept;
  /// Makes the ring's contents the dump, in O(1) (once per fault: a frozen
  /// dump is kept until clear_dump(), so the first fault's context survives);
  /// the live ring then starts again, empty.
  void freeze() noexcept;
  void clear_dump() noexcept { dump_size_ = 0; }

  std::size_t capacity() const noexcept { return ring_.size(); }
  /// Records in the ring now, oldest first.
  std::size_t size() const noexcept { return count_ < ring_.size() ? count_ : ring_.size(); }
  const TickRecord& at(std::size_t i) const noexcept;

  bool has_dump() const noexcept { return dump_size_ > 0; }
  std::size_t dump_size() const noexcept { return dump_size_; }
  /// Record i of the dump, oldest first (i < dump_size()).
  const TickRecord& dump_at(std::size_t i) const noexcept;

  /// In columns, oldest first: the dump (dump = true) or the ring as it is now.
  /// Allocates: for the owner of the loop, after the fact.
  TickRecords columns(bool dump) const;

 private:
  std::vector<TickRecord> ring_;
  std::vector<TickRecord> dump_;
  std::size_t next_ = 0;
  std::uint64_t count_ = 0;
  std::size_t dump_size_ = 0;
  std::size_t dump_oldest_ = 0;  // index of the dump's oldest record in dump_
};

}  // namespace freewrist
