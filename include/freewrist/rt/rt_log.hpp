// What leaves the real-time loop, and the thread that writes it.
//
// The loop pushes RtLogRecord (every log_decimation ticks) and RtEvent (mode
// changes, faults, the estimator's fallback, script steps) into two SpscRings
// (rt/spsc_ring.hpp); a full ring drops the record and counts it, the loop
// never waits. LogWriter, on a thread that is not real-time, pops them, writes
// the records as CSV and prints the events.
//
// The CSV is what `freewrist replay LOG.csv` reads (python/freewrist/replay.py):
// comment lines start with '#', the header names the columns, and replay takes
// t, W_x..W_z, T_x..T_z (base frame, metres) and ignores the others:
//   t          the tick's scheduled time, s since the session started
//              (k * period: regular, so a 100 Hz log needs no resampling)
//   t_wake     when the loop actually woke for it, s
//   latency_us t_wake - t (wake-up latency); compute_us the tick's own duration
//   mode, fault, status, move   names (LOCKED, watchdog, ok, ARRIVED, ...)
//   fallback   1 while targeting uses the fixed J (stale estimator)
//   W_*, T_*, Wd_* (W's set-point), q1..q6 (rad), tau1..tau3 (N m, commanded),
//   J_xx..J_zz the J targeting uses (insertion frame, row-major).
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include <Eigen/Core>

#include "freewrist/control/supervisor.hpp"
#include "freewrist/rt/spsc_ring.hpp"

namespace freewrist {

struct RtLogRecord {
  double t_s = 0.0;         // the tick's scheduled time (the log's t)
  double t_wake_s = 0.0;    // when the loop woke for it
  double latency_us = 0.0;  // t_wake - t
  double compute_us = 0.0;  // the tick's own duration
  TickRecord tick;          // what the supervisor saw and did (the columns after `fallback`)
  bool has_estimator = false;  // an estimator is attached: estimator holds its health
  EstimatorHealth estimator;

  /// Fills the record from a tick and the estimator's health (nullptr: none).
  /// Copies only: no allocation.
  void set(double t, double t_wake, double latency_us, double compute_us, const TickRecord& tick,
           const JacobianEstimator* estimator = nullptr) noexcept;
};

enum class RtEventKind : int {
  kModeChanged = 0,    // code: Mode
  kFault = 1,          // code: FaultCause
  kFallbackStarted = 2,  // the estimator went stale: targeting uses the fixed J
  kFallbackEnded = 3,    // the estimator keeps up again
  kScriptStep = 4,       // text: what the script did; code: the CommandStatus of it
  kMoveEnded = 5,        // code: MoveOutcome; value: tip error (m)
  kDeadlineMiss = 6,     // value: how late the tick ended (ns past the next deadline)
};

struct RtEvent {
  double t_s = 0.0;
  RtEventKind kind = RtEventKind::kModeChanged;
  int code = 0;
  double value = 0.0;
  const char* text = "";  // static, or owned by the script for the whole session
};

/// The CSV header line (no newline).
const char* rt_log_header() noexcept;
/// One CSV row (no newline) into buffer; returns its length (truncated to size - 1).
int format_rt_log_row(const RtLogRecord& record, char* buffer, int size) noexcept;
/// One event as a line of text for the console ("[   1.000 s] mode FREE").
std::string format_rt_event(const RtEvent& event);

class RtMcapLog;  // rt/rt_mcap.hpp

/// Pops records and events on its own (non-real-time) thread: records to a CSV
/// file (none when the path is empty) and to an MCAP log (attach_mcap), events
/// to a FILE* (stdout by default) and to the MCAP log.
class LogWriter {
 public:
  /// Opens the log (ConfigError naming the path when it cannot) and writes the
  /// comment lines and the header. The rings must outlive the writer.
  LogWriter(SpscRing<RtLogRecord>& records, SpscRing<RtEvent>& events, const std::string& path,
            const std::string& comment, std::FILE* console = stdout);
  ~LogWriter();
  LogWriter(const LogWriter&) = delete;
  LogWriter& operator=(const LogWriter&) = delete;

  /// Writes what is waiting (events first); returns the number of records and
  /// events handled. The consumer side of both rings: one thread only.
  std::size_t drain();
  /// Also writes records and events to this MCAP log (from the next drain).
  void attach_mcap(std::unique_ptr<RtMcapLog> mcap);
  /// Finishes the MCAP log (if any); false if one of its writes failed.
  bool finish();

  /// Flushes and closes the log (the destructor does too); a failure is error().
  void close();

  /// Records whole in the file (up to the first failed write).
  std::uint64_t records_written() const noexcept { return records_written_; }
  const std::string& path() const noexcept { return path_; }
  /// Empty, or the first failed write, flush or close ("'/dev/full': No space
  /// left on device"); after it nothing more is written (the rings still drain).
  const std::string& error() const noexcept { return error_; }

 private:
  SpscRing<RtLogRecord>& records_;
  SpscRing<RtEvent>& events_;
  std::string path_;
  std::FILE* file_ = nullptr;
  std::FILE* console_;
  std::unique_ptr<RtMcapLog> mcap_;
  std::uint64_t records_written_ = 0;
  std::string error_;
  void fail(const char* what, int error_number);
};

}  // namespace freewrist
