// The operating-system side of a real-time loop on Linux: SCHED_FIFO, memory
// locking, CPU pinning, and absolute-deadline sleeping on CLOCK_MONOTONIC.
//
// apply_realtime() asks for what RealtimeRequest says and reports what it got
// (it never throws): a process without CAP_SYS_NICE / an RLIMIT_RTPRIO, or
// without CAP_IPC_LOCK and a large enough RLIMIT_MEMLOCK, runs on with a
// warning, and the caller decides (freewrist-rt --require-rt refuses to run).
// Priority 80 sits above the kernel's threaded IRQ handlers (50) and below
// the watchdog / migration threads (99), as PREEMPT_RT guides recommend.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace freewrist {

struct RealtimeRequest {
  bool enabled = true;      // false: ask for nothing (a test, a laptop)
  int priority = 80;        // SCHED_FIFO priority, 1..99
  bool lock_memory = true;  // mlockall(MCL_CURRENT | MCL_FUTURE) and a prefaulted stack
  int cpu = -1;             // pin the calling thread to this CPU (-1: no pinning)
};

struct RealtimeGrant {
  bool fifo = false;  // SCHED_FIFO granted to the calling thread
  int priority = 0;
  bool memory_locked = false;
  int cpu = -1;  // the CPU it is pinned to (-1: none)
  /// One line per thing asked for and not granted (with the reason and the remedy).
  std::vector<std::string> warnings;
  /// "SCHED_FIFO priority 80, memory locked, pinned to CPU 1" (or what is missing).
  std::string summary() const;
  /// Everything the request asked for was granted.
  bool complete(const RealtimeRequest& request) const;
};

/// SCHED_FIFO and CPU pinning for the calling thread, mlockall for the
/// process, a prefaulted stack. Never throws.
RealtimeGrant apply_realtime(const RealtimeRequest& request) noexcept;
/// Undoes what apply_realtime() did: SCHED_OTHER for the calling thread,
/// munlockall for the process (e.g. after a session in a Python process).
/// The CPU pinning stays with the thread (the runner's loop thread ends).
void release_realtime(const RealtimeGrant& grant) noexcept;

/// CLOCK_MONOTONIC in nanoseconds.
std::int64_t monotonic_ns() noexcept;
/// Sleeps until the absolute CLOCK_MONOTONIC time t_ns (clock_nanosleep,
/// TIMER_ABSTIME; resumed after a signal). Returns at once if t_ns has passed.
void sleep_until_ns(std::int64_t t_ns) noexcept;

}  // namespace freewrist
