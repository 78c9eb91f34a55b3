// A deterministic in-process CAN bus for tests and simulation: no threads,
// no sockets, no time. Every port sees every frame sent by the other ports
// (CAN is a broadcast medium). A port either queues what it receives (the
// backend's port: it polls with receive()) or hands each frame at once to a
// listener (a simulated device: it answers within the sender's send()).
//
// Capacities are fixed at construction; send and receive allocate nothing.
// Faults: bus-off (every send and receive reports kBusOff until cleared) and
// a per-port receive-queue overflow (the frame is lost and counted; the
// port's next receive reports kError once, as a CAN controller overrun does).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "freewrist/hal/cia402/can_transport.hpp"

namespace freewrist {

class InProcessCanBus;

/// Receives frames synchronously from the bus (simulated devices).
class CanListener {
 public:
  virtual ~CanListener() = default;
  virtual void on_can_frame(const CanFrame& frame) noexcept = 0;
};

class InProcessCanPort final : public CanTransport {
 public:
  CanStatus send(const CanFrame& frame) noexcept override;
  CanStatus receive(CanFrame& frame) noexcept override;
  CanStatus wait_readable(double timeout_s) noexcept override;
  const char* name() const noexcept override { return "in-process"; }

  /// Frames go to the listener instead of the queue (nullptr: queue them).
  void set_listener(CanListener* listener) noexcept { listener_ = listener; }
  std::size_t pending() const noexcept { return count_; }
  std::uint64_t overflows() const noexcept { return overflows_; }
  std::uint64_t frames_sent() const noexcept { return sent_; }
  std::uint64_t frames_received() const noexcept { return received_; }

 private:
  friend class InProcessCanBus;
  InProcessCanPort(InProcessCanBus& bus, std::size_t capacity);
  void deliver(const CanFrame& frame) noexcept;

  InProcessCanBus& bus_;
  std::vector<CanFrame> ring_;
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  CanListener* listener_ = nullptr;
  bool overflowed_ = false;
  std::uint64_t overflows_ = 0;
  std::uint64_t sent_ = 0;
  std::uint64_t received_ = 0;
};

class InProcessCanBus {
 public:
  InProcessCanBus() = default;
  InProcessCanBus(const InProcessCanBus&) = delete;
  InProcessCanBus& operator=(const InProcessCanBus&) = delete;

  /// A new port with room for queue_capacity received frames (setup time).
  /// The bus owns it; the reference lives as long as the bus.
  InProcessCanPort& add_port(std::size_t queue_capacity = 1024);

  /// Fault injection: the bus goes bus-off (true) or comes back (false).
  void set_bus_off(bool bus_off) noexcept { bus_off_ = bus_off; }
  bool bus_off() const noexcept { return bus_off_; }
  std::uint64_t frames() const noexcept { return frames_; }

 private:
  friend class InProcessCanPort;
  CanStatus broadcast(const InProcessCanPort& from, const CanFrame& frame) noexcept;

  std::vector<std::unique_ptr<InProcessCanPort>> ports_;
  bool bus_off_ = false;
  std::uint64_t frames_ = 0;
  int depth_ = 0;
};

}  // namespace freewrist
