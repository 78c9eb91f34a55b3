#include "freewrist/rt/rt_log.hpp"

#include "freewrist/rt/rt_mcap.hpp"

#include <cerrno>
#include <cstring>
#include <sstream>

namespace freewrist {

void RtLogRecord::set(double t, double t_wake, double latency, double compute, const TickRecord& record,
                      const JacobianEstimator* attached) noexcept {
  t_s = t;
  t_wake_s = t_wake;
  latency_us = latency;
  compute_us = compute;
  tick = record;
  has_estimator = attached != nullptr;
  if (attached) estimator = attached->health();
}

const char* rt_log_header() noexcept {
  return "t,t_wake,latency_us,compute_us,mode,fault,status,move,fallback,"
         "W_x,W_y,W_z,T_x,T_y,T_z,Wd_x,Wd_y,Wd_z,q1,q2,q3,q4,q5,q6,tau1,tau2,tau3,"
         "J_xx,J_xy,J_xz,J_yx,J_yy,J_yz,J_zx,J_zy,J_zz";
}

int format_rt_log_row(const RtLogRecord& r, char* buffer, int size) noexcept {
  if (size <= 0) return 0;
  const TickRecord& k = r.tick;
  const Eigen::Matrix3d& J = k.I_J;
  const int n = std::snprintf(
      buffer, static_cast<std::size_t>(size),
      "%.6f,%.6f,%.1f,%.2f,%s,%s,%s,%s,%d,"
      "%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,"
      "%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,"
      "%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g",
      r.t_s, r.t_wake_s, r.latency_us, r.compute_us, to_string(k.mode), to_string(k.fault), to_string(k.status),
      to_string(k.move), k.estimator_fallback ? 1 : 0, k.O_W.x(), k.O_W.y(), k.O_W.z(), k.O_T.x(), k.O_T.y(), k.O_T.z(),
      k.O_W_setpoint.x(), k.O_W_setpoint.y(), k.O_W_setpoint.z(), k.q_active(0), k.q_active(1), k.q_active(2),
      k.q_passive(0), k.q_passive(1), k.q_passive(2), k.tau_command(0), k.tau_command(1), k.tau_command(2), J(0, 0),
      J(0, 1), J(0, 2), J(1, 0), J(1, 1), J(1, 2), J(2, 0), J(2, 1), J(2, 2));
  return n < 0 ? 0 : (n >= size ? size - 1 : n);
}

std::string format_rt_event(const RtEvent& e) {
  char head[32];
  std::snprintf(head, sizeof head, "[%8.3f s] ", e.t_s);
  std::ostringstream os;
  os << head;
  switch (e.kind) {
    case RtEventKind::kModeChanged:
      os << "mode " << to_string(static_cast<Mode>(e.code));
      break;
    case RtEventKind::kFault:
      os << "FAULT latched: " << to_string(static_cast<FaultCause>(e.code));
      break;
    case RtEventKind::kFallbackStarted:
      os << "estimator stale: targeting falls back to the fixed J (targeting.fallback_J)";
      break;
    case RtEventKind::kFallbackEnded:
      os << "estimator keeps up again: targeting uses its J";
      break;
    case RtEventKind::kScriptStep:
      os << "script: " << e.text << " (" << to_string(static_cast<CommandStatus>(e.code)) << ")";
      break;
    case RtEventKind::kMoveEnded: {
      char error[48];
      std::snprintf(error, sizeof error, "%.3f mm", e.value * 1e3);
      os << "tip move ended: " << to_string(static_cast<MoveOutcome>(e.code)) << ", tip error " << error;
      break;
    }
    case RtEventKind::kDeadlineMiss: {
      char late[48];
      std::snprintf(late, sizeof late, "%.3f ms", e.value * 1e-6);
      os << "deadline missed: the tick ended " << late << " after the next deadline";
      break;
    }
  }
  return os.str();
}

LogWriter::LogWriter(SpscRing<RtLogRecord>& records, SpscRing<RtEvent>& events, const std::string& path,
                     const std::string& comment, std::FILE* console)
    : records_(records), events_(events), path_(path), console_(console) {
  if (path_.empty()) return;
  file_ = std::fopen(path_.c_str(), "w");
  if (!file_) throw ConfigError("log: cannot open '" + path_ + "' for writing: " + std::strerror(errno));
  std::istringstream lines(comment);
  std::string line;
  bool ok = true;
  while (ok && std::getline(lines, line)) ok = std::fprintf(file_, "# %s\n", line.c_str()) >= 0;
  if (!ok || std::fprintf(file_, "%s\n", rt_log_header()) < 0 || std::fflush(file_) != 0) {
    const int error_number = errno;
    std::fclose(file_);
    file_ = nullptr;
    throw ConfigError("log: cannot write '" + path_ + "': " + std::strerror(error_number));
  }
}

LogWriter::~LogWriter() {
  if (file_) std::fclose(file_);
}

void LogWriter::fail(const char* what, int error_number) {
  if (error_.empty())
    error_ = std::string(what) + " '" + path_ + "' failed after " + std::to_string(records_written_) +
             " records: " + std::strerror(error_number);
}

void LogWriter::close() {
  if (!file_) return;
  if (error_.empty() && std::fflush(file_) != 0) fail("flushing", errno);
  if (std::fclose(file_) != 0) fail("closing", errno);
  file_ = nullptr;
}

void LogWriter::attach_mcap(std::unique_ptr<RtMcapLog> mcap) { mcap_ = std::move(mcap); }

bool LogWriter::finish() {
  if (!mcap_) return true;
  const bool ok = mcap_->close();
  mcap_.reset();
  return ok;
}

std::size_t LogWriter::drain() {
  std::size_t handled = 0;
  RtEvent event;
  while (events_.try_pop(event)) {
    if (console_) std::fprintf(console_, "%s\n", format_rt_event(event).c_str());
    if (mcap_) mcap_->write(event);
    ++handled;
  }
  if (console_ && handled) std::fflush(console_);
  RtLogRecord record;
  char row[1024];
  std::uint64_t pending = 0;  // records in the stdio buffer: written once flushed
  while (records_.try_pop(record)) {
    if (file_ && error_.empty()) {
      const int n = format_rt_log_row(record, row, sizeof row);
      row[n] = '\n';
      if (std::fwrite(row, 1, static_cast<std::size_t>(n) + 1, file_) != static_cast<std::size_t>(n) + 1)
        fail("writing", errno);
      else
        ++pending;
    }
    if (mcap_) {
      mcap_->write(record);
      if (!file_) ++records_written_;  // an MCAP log alone: its records
    }
    ++handled;
  }
  // A record counts as written once the kernel took it (the disk full shows here).
  if (pending && error_.empty()) {
    if (std::fflush(file_) != 0)
      fail("writing", errno);
    else
      records_written_ += pending;
  }
  return handled;
}

}  // namespace freewrist
