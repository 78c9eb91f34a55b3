// The production transport: a Linux SocketCAN raw socket (CAN_RAW) bound to
// one interface (can0, vcan0, ...), non-blocking. Bus-off is seen through
// the controller's error frames (CAN_ERR_BUSOFF), which the socket
// subscribes to; a send on a downed interface reports kBusOff too.
//
// Bring the interface up first (root): ip link set can0 up type can bitrate 1000000
// See README.md "Running on a real CAN bus".
#pragma once

#include <string>

#include <linux/can.h>

#include "freewrist/config_error.hpp"
#include "freewrist/hal/cia402/can_transport.hpp"

namespace freewrist {

/// struct can_frame <-> CanFrame (id flags, dlc, data), exposed for tests.
struct can_frame to_socketcan(const CanFrame& frame) noexcept;
CanFrame from_socketcan(const struct can_frame& frame) noexcept;
/// True when an error frame reports that the controller went bus-off.
bool is_bus_off_error(const CanFrame& frame) noexcept;
/// The bus-off latch after receiving `frame`: set by a bus-off error frame,
/// cleared by the error frame the kernel sends when it restarts the
/// controller (ip link set can0 type can restart-ms 100, or a manual restart).
bool bus_off_after(bool bus_off, const CanFrame& frame) noexcept;

class SocketCanTransport final : public CanTransport {
 public:
  /// Opens and binds the socket. Throws ConfigError naming the interface and
  /// the reason (no such interface, no CAN support in the kernel, ...).
  explicit SocketCanTransport(const std::string& interface_name);
  ~SocketCanTransport() override;

  CanStatus send(const CanFrame& frame) noexcept override;
  CanStatus receive(CanFrame& frame) noexcept override;
  CanStatus wait_readable(double timeout_s) noexcept override;
  const char* name() const noexcept override { return interface_.c_str(); }

  /// While bus-off, receive() keeps reading the socket and clears the latch on
  /// the controller's restart frame (bus_off_after), so that recover() can
  /// reconfigure the nodes. clear_bus_off() forces it (tests, tools).
  void clear_bus_off() noexcept { bus_off_ = false; }
  bool bus_off() const noexcept { return bus_off_; }

 private:
  std::string interface_;
  int fd_ = -1;
  bool bus_off_ = false;
};

}  // namespace freewrist
