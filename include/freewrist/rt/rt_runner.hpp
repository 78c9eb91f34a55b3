// The real-time runner behind freewrist-rt (apps/freewrist_rt, docs/rt.md):
// the supervisor (controller + estimator) on a backend at the loop's period,
// woken at absolute deadlines (clock_nanosleep TIMER_ABSTIME on
// CLOCK_MONOTONIC), with SCHED_FIFO, mlockall and CPU pinning when granted.
//
// One session:
//   - run_session() starts the loop on its own thread (the real-time one) and
//     writes the log on the calling thread (not real-time): records and events
//     leave the loop through lock-free SPSC rings, a full ring drops and counts;
//   - the loop enables the supervisor, then each period: sleep until the
//     deadline, the script's steps that are due (modes, a simulated push, a
//     tip move), supervisor.tick(real time since the start) - the supervisor's
//     watchdog sees the real lateness - the plant's end of period, the events
//     (mode changes, faults, the estimator's fallback to the fixed J and back,
//     a move's end), a log record every log_decimation ticks;
//   - a tick that ends after the next deadline is a deadline miss: the loop
//     skips the deadlines already past (never a burst of catch-up ticks), and
//     the supervisor sees the longer interval (its overrun count, its FAULT
//     after max_tick_interval_periods);
//   - at the end (duration, or *stop set by a signal handler) the supervisor
//     is disabled (brakes on) and the report holds the period jitter, the
//     wake-up latency and the tick's compute time (p50, p99, p99.9, max),
//     the overruns, the dropped records and the fallback events.
// Nothing in the loop allocates, locks or throws (the histograms and rings
// are allocated before it starts; the script's commands run between ticks).
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/rt/latency_histogram.hpp"
#include "freewrist/rt/realtime.hpp"
#include "freewrist/rt/rt_mcap.hpp"

namespace freewrist {

/// What the loop drives: a backend, its end-of-period hook and (in
/// simulation) the hand that can push at W. The plants of freewrist-rt
/// (the simulated arm, the simulated CiA 402 stack, a robot on SocketCAN)
/// are built by its plant factory (apps/freewrist_rt/plant.hpp).
class RtPlant {
 public:
  virtual ~RtPlant() = default;
  /// "sim", "cia402-sim", "cia402:can0".
  virtual std::string name() const = 0;
  virtual JointBackend& backend() noexcept = 0;
  /// After each tick (the simulated CiA 402 rig closes its SYNC period).
  virtual void after_tick() noexcept {}
  /// A force on the robot at W (base frame, N); false when the plant is a
  /// real robot (the clinician's hand does that).
  virtual bool set_external_force(const Eigen::Vector3d& /*O_force_n*/) noexcept { return false; }
  /// What the plant measured of its buses since the backend became active
  /// ("" when it measures nothing): the simulated CAN buses' load per period.
  virtual std::string bus_report() const { return std::string(); }
};

// ---------------------------------------------------------------- the script

enum class ScriptAction : int {
  kMode = 0,     // request_mode(mode)
  kForce = 1,    // the simulated hand's force at W (base frame, N)
  kTipMove = 2,  // start_tip_move to T + vector (base frame, m), open loop (Eq. 4)
};

struct ScriptStep {
  double t_s = 0.0;
  ScriptAction action = ScriptAction::kMode;
  Mode mode = Mode::kLocked;
  Eigen::Vector3d vector = Eigen::Vector3d::Zero();
  std::string label;
};

/// The clinician's hand in simulation: between start_s and end_s it moves W
/// by offset (base frame) and back (a raised cosine), through a compliant grip
/// (HandGuidedEnvironment), then lets go.
struct HandStroke {
  double start_s = 0.0;
  double end_s = 0.0;
  Eigen::Vector3d O_offset_m = Eigen::Vector3d::Zero();
};

/// Timed commands run between ticks (the supervisor is enabled, LOCKED, at 0),
/// and the stroke of the simulated clinician's hand (a simulated plant puts
/// it in its environment: apps/freewrist_rt/plant.hpp).
class SessionScript {
 public:
  /// Over a session of duration_s: FREE at 10 % while the hand moves the probe
  /// 10 mm sideways and back (until 30 %), LOCKED at 35 %, a 5 N push down at
  /// W from 40 % to 60 %, and at 70 % an open-loop tip move by tip_move_m when given.
  static SessionScript demo(double duration_s, const std::optional<Eigen::Vector3d>& tip_move_m = std::nullopt);
  /// LOCKED where it is enabled, for the whole session.
  static SessionScript hold();
  /// "demo" or "hold" (ConfigError otherwise).
  static SessionScript by_name(const std::string& name, double duration_s,
                               const std::optional<Eigen::Vector3d>& tip_move_m = std::nullopt);

  void add(ScriptStep step);  // kept sorted by time
  const std::vector<ScriptStep>& steps() const noexcept { return steps_; }

  std::optional<HandStroke> hand;

 private:
  std::vector<ScriptStep> steps_;
};

// ---------------------------------------------------------------- the session

/// Bounds of the runner's options (run_session refuses values outside them).
inline constexpr double kMaxSessionDurationS = 1e7;            // 116 days
inline constexpr std::size_t kMaxLogRingCapacity = 1u << 20;  // records (about 0.5 GB)
inline constexpr double kMinLogRateHz = 0.01;                 // one record every 100 s

/// Ticks per log record for a log rate (Hz) at the loop's period (s): the
/// rate must be finite, >= kMinLogRateHz and at most one record per tick
/// (ConfigError naming `field` otherwise, never a silent clamp).
int log_decimation_for(double log_rate_hz, double period_s, const std::string& field = "log rate");

/// The watchdog for a simulated plant on a shared machine without real-time
/// guarantees (config/vm_gains.toml holds the same values; never for the
/// robot): a tick may come up to 20 periods late, 100 late ticks in a row.
/// freewrist-rt uses it for sim and cia402-sim when no --gains is given.
WatchdogConfig shared_machine_watchdog() noexcept;

/// Exit codes of a session (freewrist-rt's exit status, RtReport::exit_code).
enum RtExit : int {
  kRtExitOk = 0,             // ran without a FAULT
  kRtExitUsage = 2,          // a bad option or file
  kRtExitFault = 3,          // the supervisor latched a FAULT
  kRtExitRealtimeRefused = 4,
  kRtExitEnableRefused = 5,
  kRtExitLogFailed = 6,      // the log (or the JSON summary) could not be written, whole
  kRtExitMoveCut = 7,        // the session ended while the tip move was still under way
};
/// One line per exit code ("the supervisor latched a FAULT").
const char* rt_exit_meaning(int exit_code) noexcept;

struct RtRunnerOptions {
  double duration_s = 10.0;
  RealtimeRequest realtime;
  /// Refuse to run (exit_code 4) unless everything realtime asked for was granted.
  bool require_realtime = false;
  /// The CSV log (freewrist replay reads it); empty: no log.
  std::string log_path;
  /// One record every this many ticks (10: 100 Hz, the estimator's rate).
  int log_decimation = 10;
  std::size_t log_ring_capacity = 4096;  // records (a power of two, at most kMaxLogRingCapacity)
  std::size_t event_ring_capacity = 256;
  /// Comment lines at the top of the log (run settings).
  std::string log_comment;
  /// The MCAP log (rt/rt_mcap.hpp: Foxglove, freewrist replay); empty: none.
  /// The same records as the CSV, the events, and the robot's frames from model.
  std::string mcap_path;
  McapScene mcap_scene;
  ApolloModel model;
  /// Where events are printed while the session runs (nullptr: nowhere).
  std::FILE* console = stdout;
  /// Set by a signal handler to end the session early (checked every tick).
  const std::atomic<bool>* stop = nullptr;
  /// Arrival tolerance and timeout of the script's tip move.
  double tip_tolerance_m = 0.1e-3;
  double tip_timeout_s = 10.0;
};

struct RtReport {
  /// Empty when the session ran; else why it did not (real time required and
  /// not granted, enable refused, the log could not be opened).
  std::string error;
  /// RtExit. When several apply: 3 (FAULT) before 6 (log) before 7 (move cut).
  int exit_code = 0;
  /// Empty, or why the log could not be written whole (a failed write, flush
  /// or close: the disk full, an I/O error); the records before it were written.
  std::string log_error;
  RealtimeGrant realtime;
  RealtimeRequest requested;
  std::string plant;
  double period_s = 0.0;
  double duration_s = 0.0;  // wall time of the loop
  std::uint64_t ticks = 0;
  /// Ticks that ended after the next deadline, and the deadlines skipped for them.
  std::uint64_t deadline_misses = 0;
  std::uint64_t skipped_deadlines = 0;
  /// The supervisor's own count: ticks later than (1 + overrun_tolerance) periods.
  std::uint64_t supervisor_overruns = 0;
  LatencySummary period;   // interval between successive wake-ups
  LatencySummary latency;  // wake-up - deadline
  LatencySummary compute;  // script + tick + plant, per tick
  std::uint64_t log_records = 0;   // written to the log
  std::uint64_t log_dropped = 0;   // lost to a full ring
  std::uint64_t events_dropped = 0;
  std::uint64_t fallback_events = 0;  // times the estimator went stale (targeting fell back to the fixed J)
  double fallback_time_s = 0.0;
  std::uint64_t estimator_updates = 0;
  std::uint64_t mode_changes = 0;
  Mode final_mode = Mode::kDisabled;
  FaultCause fault = FaultCause::kNone;
  double fault_time_s = 0.0;
  /// The script's tip move: whether it was asked for, the command's status,
  /// when it started, how it ended (kActive: cut by the session's end), its tip error.
  bool tip_move_requested = false;
  CommandStatus tip_move_status = CommandStatus::kAccepted;
  double tip_move_start_s = 0.0;
  MoveOutcome tip_move_outcome = MoveOutcome::kNone;
  double tip_move_error_m = 0.0;
  bool tip_move_cut_by_end() const noexcept {
    return tip_move_requested && tip_move_status == CommandStatus::kAccepted && tip_move_outcome == MoveOutcome::kActive;
  }

  /// The exit summary freewrist-rt prints.
  std::string summary() const;
};

/// Runs one session (see the top of this file). The supervisor must drive
/// plant.backend() and be DISABLED; its estimator, insertion frame and
/// workspace are the caller's. Blocks for the session. Throws ConfigError
/// for bad options (before anything runs).
RtReport run_session(RtPlant& plant, Supervisor& supervisor, const SessionScript& script,
                     const RtRunnerOptions& options);

}  // namespace freewrist
