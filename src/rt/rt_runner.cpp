#include "freewrist/rt/rt_runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <sstream>
#include <thread>

#include "freewrist/rt/rt_log.hpp"

namespace freewrist {
namespace {

std::int64_t to_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

}  // namespace

// ---------------------------------------------------------------- the script

void SessionScript::add(ScriptStep step) {
  const auto at = std::upper_bound(steps_.begin(), steps_.end(), step.t_s,
                                   [](double t, const ScriptStep& s) { return t < s.t_s; });
  steps_.insert(at, std::move(step));
}

SessionScript SessionScript::hold() { return SessionScript{}; }

SessionScript SessionScript::demo(double duration_s, const std::optional<Eigen::Vector3d>& tip_move_m) {
  SessionScript s;
  const double d = duration_s;
  s.hand = HandStroke{0.1 * d, 0.3 * d, Eigen::Vector3d(0.0, 0.01, 0.0)};
  s.add({0.1 * d, ScriptAction::kMode, Mode::kFree, Eigen::Vector3d::Zero(),
         "FREE: the hand moves the probe 10 mm sideways and back"});
  s.add({0.35 * d, ScriptAction::kMode, Mode::kLocked, Eigen::Vector3d::Zero(), "LOCKED where the probe is"});
  s.add({0.4 * d, ScriptAction::kForce, Mode::kLocked, Eigen::Vector3d(0.0, 0.0, -5.0), "a 5 N push down at W"});
  s.add({0.6 * d, ScriptAction::kForce, Mode::kLocked, Eigen::Vector3d::Zero(), "the push ends"});
  if (tip_move_m) s.add({0.7 * d, ScriptAction::kTipMove, Mode::kAdjustment, *tip_move_m, "open-loop tip move"});
  return s;
}

SessionScript SessionScript::by_name(const std::string& name, double duration_s,
                                     const std::optional<Eigen::Vector3d>& tip_move_m) {
  if (name == "demo") return demo(duration_s, tip_move_m);
  if (name == "hold") {
    SessionScript s = hold();
    if (tip_move_m)
      s.add({0.5 * duration_s, ScriptAction::kTipMove, Mode::kAdjustment, *tip_move_m, "open-loop tip move"});
    return s;
  }
  throw ConfigError("script: unknown '" + name + "' (expected demo or hold)");
}

// ---------------------------------------------------------------- the report

int log_decimation_for(double log_rate_hz, double period_s, const std::string& field) {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) throw ConfigError("period_s: must be finite and > 0");
  const double per_tick_hz = 1.0 / period_s;
  if (!std::isfinite(log_rate_hz) || !(log_rate_hz >= kMinLogRateHz) || log_rate_hz > per_tick_hz * (1.0 + 1e-9)) {
    std::ostringstream os;
    os << field << ": must be between " << kMinLogRateHz << " and " << per_tick_hz
       << " Hz (one record per tick), got " << log_rate_hz;
    throw ConfigError(os.str());
  }
  return static_cast<int>(std::max(1.0, std::round(per_tick_hz / log_rate_hz)));
}

WatchdogConfig shared_machine_watchdog() noexcept {
  WatchdogConfig w;
  w.max_tick_interval_periods = 20.0;
  w.max_consecutive_overruns = 100;
  return w;
}

const char* rt_exit_meaning(int exit_code) noexcept {
  switch (exit_code) {
    case kRtExitOk: return "the session ran without a FAULT";
    case kRtExitUsage: return "a bad option or file";
    case kRtExitFault: return "the supervisor latched a FAULT";
    case kRtExitRealtimeRefused: return "real time was required and refused";
    case kRtExitEnableRefused: return "the backend would not enable";
    case kRtExitLogFailed: return "the log or the JSON summary could not be written whole";
    case kRtExitMoveCut: return "the session ended while the tip move was still under way";
    default: return "unknown exit code";
  }
}

namespace {

std::string us(double ns) {
  char b[32];
  std::snprintf(b, sizeof b, "%9.1f", ns * 1e-3);
  return b;
}

std::string line(const char* what, const LatencySummary& s) {
  std::string out = what;
  out.resize(28, ' ');
  return out + "p50 " + us(s.p50_ns) + "  p99 " + us(s.p99_ns) + "  p99.9 " + us(s.p999_ns) + "  max " +
         us(s.max_ns) + "  (us, " + std::to_string(s.count) + " samples)\n";
}

}  // namespace

std::string RtReport::summary() const {
  std::ostringstream os;
  char b[256];
  os << "freewrist-rt summary\n";
  std::snprintf(b, sizeof b, "  plant %s, %.3f s at %.0f Hz: %llu ticks\n", plant.c_str(), duration_s,
                period_s > 0 ? 1.0 / period_s : 0.0, static_cast<unsigned long long>(ticks));
  os << b;
  os << "  real time: " << realtime.summary() << (requested.enabled ? "" : " (not requested: --no-rt)") << "\n";
  for (const std::string& w : realtime.warnings) os << "  warning: " << w << "\n";
  if (!error.empty()) {
    os << "  error: " << error << "\n";
    return os.str();
  }
  os << "  " << line("period", period) << "  " << line("wake-up latency", latency) << "  "
     << line("tick compute", compute);
  std::snprintf(b, sizeof b,
                "  overruns: %llu deadline misses (%llu deadlines skipped), %llu late ticks seen by the supervisor\n",
                static_cast<unsigned long long>(deadline_misses), static_cast<unsigned long long>(skipped_deadlines),
                static_cast<unsigned long long>(supervisor_overruns));
  os << b;
  std::snprintf(b, sizeof b, "  log: %llu records written, %llu dropped (ring full), %llu events dropped\n",
                static_cast<unsigned long long>(log_records), static_cast<unsigned long long>(log_dropped),
                static_cast<unsigned long long>(events_dropped));
  os << b;
  if (!log_error.empty()) os << "  log: FAILED, the log is incomplete: " << log_error << "\n";
  std::snprintf(b, sizeof b, "  estimator: %llu updates, %llu fallback events (%.3f s on the fixed J)\n",
                static_cast<unsigned long long>(estimator_updates), static_cast<unsigned long long>(fallback_events),
                fallback_time_s);
  os << b;
  os << "  end: mode " << to_string(final_mode) << ", fault " << to_string(fault);
  if (fault != FaultCause::kNone) {
    std::snprintf(b, sizeof b, " at %.3f s", fault_time_s);
    os << b;
  }
  os << "; then disabled (brakes on)\n";
  if (tip_move_requested) {
    std::snprintf(b, sizeof b, "  tip move: started at %.3f s, ", tip_move_start_s);
    if (tip_move_status != CommandStatus::kAccepted) {
      os << "  tip move: refused (" << to_string(tip_move_status) << ")\n";
    } else if (tip_move_outcome == MoveOutcome::kNone) {
      os << "  tip move: not started (the session ended first)\n";
    } else if (tip_move_cut_by_end()) {
      os << b << "CUT by the session's end while under way (exit 7)\n";
    } else {
      char e[64];
      std::snprintf(e, sizeof e, ", tip error %.3f mm\n", tip_move_error_m * 1e3);
      os << b << "ended " << to_string(tip_move_outcome) << e;
    }
  }
  return os.str();
}

// ---------------------------------------------------------------- the session

namespace {

struct Loop {
  RtPlant& plant;
  Supervisor& supervisor;
  const SessionScript& script;
  const RtRunnerOptions& options;
  SpscRing<RtLogRecord>& records;
  SpscRing<RtEvent>& events;
  RtReport& report;
  std::atomic<bool> grant_ready{false};  // report.realtime is set (published to the writer thread)
  LatencyHistogram period{100'000'000, 1'000};  // 1 us bins to 100 ms
  LatencyHistogram latency{100'000'000, 1'000};
  LatencyHistogram compute{10'000'000, 100};  // 0.1 us bins to 10 ms

  void event(double t, RtEventKind kind, int code = 0, double value = 0.0, const char* text = "") noexcept {
    RtEvent e;
    e.t_s = t;
    e.kind = kind;
    e.code = code;
    e.value = value;
    e.text = text;
    events.try_push(e);
  }

  void apply(const ScriptStep& step, double t) noexcept {
    CommandStatus status = CommandStatus::kAccepted;
    try {
      switch (step.action) {
        case ScriptAction::kMode:
          status = supervisor.request_mode(step.mode);
          break;
        case ScriptAction::kForce:
          if (!plant.set_external_force(step.vector)) {
            event(t, RtEventKind::kScriptStep, static_cast<int>(CommandStatus::kRejectedInvalid), 0.0,
                  "no simulated hand on this plant: push skipped");
            return;
          }
          break;
        case ScriptAction::kTipMove: {
          TipMoveRequest request;
          request.O_T_target = supervisor.last_tick().O_T + step.vector;
          request.law = TipLaw::kOpenLoop;
          request.tolerance_m = options.tip_tolerance_m;
          request.timeout_s = options.tip_timeout_s;
          report.tip_move_start_s = t;
          status = supervisor.start_tip_move(request);
          break;
        }
      }
    } catch (...) {
      status = CommandStatus::kRejectedInvalid;
    }
    if (step.action == ScriptAction::kTipMove) report.tip_move_status = status;
    event(t, RtEventKind::kScriptStep, static_cast<int>(status), 0.0, step.label.c_str());
  }

  void run() noexcept {
    report.realtime = apply_realtime(options.realtime);
    if (!report.realtime.fifo) {
      char b[320];
      std::snprintf(b, sizeof b,
                    "no SCHED_FIFO: on a loaded machine the loop can stall for tens of ms, and the watchdog "
                    "(%.0f periods, %d late ticks in a row) then latches FAULT; run with SCHED_FIFO (root or "
                    "CAP_SYS_NICE, docs/rt.md)",
                    supervisor.config().watchdog.max_tick_interval_periods,
                    supervisor.config().watchdog.max_consecutive_overruns);
      report.realtime.warnings.emplace_back(b);
    }
    grant_ready.store(true, std::memory_order_release);
    if (options.require_realtime && !report.realtime.complete(options.realtime)) {
      report.error = "real time was required (--require-rt) and not granted";
      report.exit_code = kRtExitRealtimeRefused;
      release_realtime(report.realtime);
      return;
    }
    const double period_s = supervisor.config().period_s;
    const std::int64_t P = to_ns(period_s);
    const std::int64_t n_deadlines = std::max<std::int64_t>(1, to_ns(options.duration_s) / P);
    const std::int64_t t0 = monotonic_ns();
    const CommandStatus enabled = supervisor.enable(0.0);
    if (enabled != CommandStatus::kAccepted) {
      report.error = std::string("the supervisor refused to enable: ") + to_string(enabled) +
                     " (the backend's configure/activate/read failed)";
      report.exit_code = kRtExitEnableRefused;
      release_realtime(report.realtime);
      return;
    }
    event(0.0, RtEventKind::kModeChanged, static_cast<int>(supervisor.mode()));
    Mode last_mode = supervisor.mode();
    bool last_fallback = supervisor.estimator_fallback();
    MoveOutcome last_move = supervisor.move_result().outcome;
    std::size_t next_step = 0;
    const std::vector<ScriptStep>& steps = script.steps();
    const int decimation = std::max(1, options.log_decimation);
    std::int64_t next_log = decimation;
    std::int64_t last_wake = t0;
    std::int64_t k = 1;
    RtLogRecord record;
    while (k <= n_deadlines) {
      if (options.stop && options.stop->load(std::memory_order_relaxed)) break;
      const std::int64_t deadline = t0 + k * P;
      sleep_until_ns(deadline);
      const std::int64_t wake = monotonic_ns();
      latency.add(wake - deadline);
      if (report.ticks > 0) period.add(wake - last_wake);
      last_wake = wake;
      const double t_sched = static_cast<double>(k * P) * 1e-9;
      while (next_step < steps.size() && steps[next_step].t_s <= t_sched) apply(steps[next_step++], t_sched);

      supervisor.tick(static_cast<double>(wake - t0) * 1e-9);
      plant.after_tick();
      const std::int64_t done = monotonic_ns();
      compute.add(done - wake);
      ++report.ticks;

      const TickRecord& tick = supervisor.last_tick();
      if (tick.mode != last_mode) {
        ++report.mode_changes;
        event(t_sched, tick.mode == Mode::kFault ? RtEventKind::kFault : RtEventKind::kModeChanged,
              tick.mode == Mode::kFault ? static_cast<int>(tick.fault) : static_cast<int>(tick.mode));
        if (tick.mode == Mode::kFault) report.fault_time_s = t_sched;
        last_mode = tick.mode;
      }
      if (tick.estimator_fallback != last_fallback) {
        if (tick.estimator_fallback) ++report.fallback_events;
        event(t_sched, tick.estimator_fallback ? RtEventKind::kFallbackStarted : RtEventKind::kFallbackEnded);
        last_fallback = tick.estimator_fallback;
      }
      if (tick.estimator_fallback) report.fallback_time_s += period_s;
      if (last_move == MoveOutcome::kActive && tick.move != MoveOutcome::kActive)
        event(t_sched, RtEventKind::kMoveEnded, static_cast<int>(tick.move), supervisor.move_result().tip_error_m);
      last_move = tick.move;
      if (k >= next_log) {
        record.set(t_sched, static_cast<double>(wake - t0) * 1e-9, static_cast<double>(wake - deadline) * 1e-3,
                   static_cast<double>(done - wake) * 1e-3, tick, supervisor.estimator());
        records.try_push(record);
        while (next_log <= k) next_log += decimation;
      }

      // The next deadline; if it has already passed, skip to the first one ahead.
      std::int64_t next = k + 1;
      if (done > t0 + next * P) {
        ++report.deadline_misses;
        if (report.deadline_misses <= 20)
          event(t_sched, RtEventKind::kDeadlineMiss, 0, static_cast<double>(done - (t0 + next * P)));
        const std::int64_t ahead = (done - t0) / P + 1;
        // Only the session's own deadlines count as skipped.
        report.skipped_deadlines += static_cast<std::uint64_t>(std::min(ahead, n_deadlines + 1) - next);
        next = ahead;
      }
      k = next;
    }
    report.duration_s = static_cast<double>(monotonic_ns() - t0) * 1e-9;
    report.final_mode = supervisor.mode();
    report.fault = supervisor.fault_cause();
    report.supervisor_overruns = supervisor.overruns();
    report.estimator_updates = supervisor.estimator_updates();
    report.tip_move_outcome = supervisor.move_result().outcome;
    report.tip_move_error_m = supervisor.move_result().tip_error_m;
    try {
      supervisor.disable();  // brakes on, zero torque, backend deactivated
    } catch (...) {
    }
    event(report.duration_s, RtEventKind::kModeChanged, static_cast<int>(supervisor.mode()));
    release_realtime(report.realtime);
  }
};

}  // namespace

RtReport run_session(RtPlant& plant, Supervisor& supervisor, const SessionScript& script,
                     const RtRunnerOptions& options) {
  if (!(options.duration_s > 0.0) || !(options.duration_s <= kMaxSessionDurationS)) {
    std::ostringstream os;
    os << "duration: must be > 0 and at most " << kMaxSessionDurationS << " s, got " << options.duration_s;
    throw ConfigError(os.str());
  }
  if (options.log_decimation < 1) throw ConfigError("log decimation: must be >= 1");
  const std::size_t ring = options.log_ring_capacity;
  if (ring < 2 || ring > kMaxLogRingCapacity || (ring & (ring - 1)) != 0)
    throw ConfigError("log ring capacity: must be a power of two from 2 to " + std::to_string(kMaxLogRingCapacity) +
                      " records, got " + std::to_string(ring));
  if (supervisor.mode() != Mode::kDisabled) throw ConfigError("run_session: the supervisor must be DISABLED");
  RtReport report;
  report.requested = options.realtime;
  report.plant = plant.name();
  report.period_s = supervisor.config().period_s;
  for (const ScriptStep& step : script.steps()) report.tip_move_requested |= step.action == ScriptAction::kTipMove;
  SpscRing<RtLogRecord> records(options.log_ring_capacity);
  SpscRing<RtEvent> events(options.event_ring_capacity);
  std::unique_ptr<LogWriter> writer;
  try {
    writer = std::make_unique<LogWriter>(records, events, options.log_path, options.log_comment, options.console);
    if (!options.mcap_path.empty()) {
      const std::uint64_t epoch_ns = static_cast<std::uint64_t>(
          std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
              .count());
      writer->attach_mcap(std::make_unique<RtMcapLog>(options.mcap_path, options.model, options.mcap_scene,
                                                      options.log_comment, epoch_ns));
    }
  } catch (const ConfigError& e) {
    report.error = e.what();
    report.exit_code = kRtExitLogFailed;
    return report;
  }
  Loop loop{plant, supervisor, script, options, records, events, report};
  std::atomic<bool> finished{false};
  std::thread rt([&] {
    loop.run();
    finished.store(true, std::memory_order_release);
  });
  // This thread writes the log and prints the events while the loop runs.
  bool warned = false;
  while (!finished.load(std::memory_order_acquire)) {
    if (!warned && loop.grant_ready.load(std::memory_order_acquire)) {
      for (const std::string& w : report.realtime.warnings) std::fprintf(stderr, "freewrist-rt: warning: %s\n", w.c_str());
      warned = true;
    }
    if (writer->drain() == 0) {
      const timespec idle{0, 2000000L};
      nanosleep(&idle, nullptr);
    }
  }
  rt.join();
  if (!warned)
    for (const std::string& w : report.realtime.warnings) std::fprintf(stderr, "freewrist-rt: warning: %s\n", w.c_str());
  writer->drain();
  const bool mcap_whole = writer->finish();
  writer->close();
  report.log_error = writer->error();
  if (!mcap_whole && report.log_error.empty())
    report.log_error = "writing the MCAP log '" + options.mcap_path + "' failed";
  report.period = loop.period.summary();
  report.latency = loop.latency.summary();
  report.compute = loop.compute.summary();
  report.log_records = writer->records_written();
  report.log_dropped = records.dropped();
  report.events_dropped = events.dropped();
  if (report.error.empty()) {
    if (report.fault != FaultCause::kNone)
      report.exit_code = kRtExitFault;
    else if (!report.log_error.empty())
      report.exit_code = kRtExitLogFailed;
    else if (report.tip_move_cut_by_end())
      report.exit_code = kRtExitMoveCut;
    else
      report.exit_code = kRtExitOk;
  }
  return report;
}

}  // namespace freewrist
