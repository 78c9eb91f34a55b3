#include "freewrist/rt/realtime.hpp"

#include <cerrno>
#include <cstring>
#include <ctime>

#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/mman.h>
#include <sys/resource.h>

namespace freewrist {
namespace {

constexpr std::size_t kStackPrefaultBytes = 256 * 1024;

// Touch the stack once so that its pages are mapped (and locked) before the loop.
__attribute__((noinline)) void prefault_stack() noexcept {
  volatile unsigned char stack[kStackPrefaultBytes];
  for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
}

std::string reason(int error) { return std::strerror(error); }

}  // namespace

std::string RealtimeGrant::summary() const {
  std::string s = fifo ? "SCHED_FIFO priority " + std::to_string(priority) : "SCHED_OTHER (not real-time)";
  s += memory_locked ? ", memory locked" : ", memory not locked";
  s += cpu >= 0 ? ", pinned to CPU " + std::to_string(cpu) : ", not pinned";
  return s;
}

bool RealtimeGrant::complete(const RealtimeRequest& request) const {
  if (!request.enabled) return true;
  return fifo && (!request.lock_memory || memory_locked) && (request.cpu < 0 || cpu == request.cpu);
}

RealtimeGrant apply_realtime(const RealtimeRequest& request) noexcept {
  RealtimeGrant grant;
  if (!request.enabled) return grant;
  // The smallest timer slack (a SCHED_OTHER thread's sleeps are otherwise
  // rounded up by 50 us; SCHED_FIFO ignores it).
  prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  try {
    if (request.cpu >= 0) {
      cpu_set_t set;
      CPU_ZERO(&set);
      CPU_SET(request.cpu, &set);
      const int error = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
      if (error == 0) {
        grant.cpu = request.cpu;
      } else {
        grant.warnings.push_back("cannot pin to CPU " + std::to_string(request.cpu) + ": " + reason(error) +
                                 " (is it online and in this process's cpuset?)");
      }
    }
    if (request.lock_memory) {
      if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
        grant.memory_locked = true;
        prefault_stack();
      } else {
        const int error = errno;
        rlimit limit{};
        getrlimit(RLIMIT_MEMLOCK, &limit);
        grant.warnings.push_back("mlockall failed: " + reason(error) + " (RLIMIT_MEMLOCK " +
                                 std::to_string(limit.rlim_cur / 1024) +
                                 " KiB; run as root, give CAP_IPC_LOCK, or raise memlock in "
                                 "/etc/security/limits.conf): page faults may stall the loop");
      }
    }
    const int priority = request.priority < 1 ? 1 : (request.priority > 99 ? 99 : request.priority);
    sched_param param{};
    param.sched_priority = priority;
    const int error = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
    if (error == 0) {
      grant.fifo = true;
      grant.priority = priority;
    } else {
      rlimit limit{};
      getrlimit(RLIMIT_RTPRIO, &limit);
      grant.warnings.push_back("SCHED_FIFO priority " + std::to_string(priority) + " refused: " + reason(error) +
                               " (RLIMIT_RTPRIO " + std::to_string(limit.rlim_cur) +
                               "; run as root, give CAP_SYS_NICE, or set rtprio in "
                               "/etc/security/limits.conf): the loop runs under SCHED_OTHER and will jitter");
    }
  } catch (...) {
    // Only string formatting can throw here; what was granted stays granted.
  }
  return grant;
}

void release_realtime(const RealtimeGrant& grant) noexcept {
  if (grant.fifo) {
    sched_param param{};
    param.sched_priority = 0;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &param);
  }
  if (grant.memory_locked) munlockall();
  // The CPU pinning is the thread's: it ends with the loop's thread.
}

std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t t_ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t_ns % 1000000000LL);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace freewrist
