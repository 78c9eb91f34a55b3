#include "freewrist/hal/cia402/socketcan_transport.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>

#include <fcntl.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "freewrist/config_error.hpp"

namespace freewrist {

struct can_frame to_socketcan(const CanFrame& frame) noexcept {
  struct can_frame out;
  std::memset(&out, 0, sizeof(out));
  if (frame.extended()) {
    out.can_id = (frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
  } else {
    out.can_id = frame.id & CAN_SFF_MASK;
  }
  if (frame.remote()) out.can_id |= CAN_RTR_FLAG;
  if (frame.error()) out.can_id = (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  out.can_dlc = frame.dlc > 8 ? 8 : frame.dlc;
  std::memcpy(out.data, frame.data, 8);
  return out;
}

CanFrame from_socketcan(const struct can_frame& frame) noexcept {
  CanFrame out;
  if (frame.can_id & CAN_ERR_FLAG) {
    out.flags = CanFrame::kError;
    out.id = frame.can_id & CAN_ERR_MASK;
  } else if (frame.can_id & CAN_EFF_FLAG) {
    out.flags = CanFrame::kExtended;
    out.id = frame.can_id & CAN_EFF_MASK;
  } else {
    out.id = frame.can_id & CAN_SFF_MASK;
  }
  if (frame.can_id & CAN_RTR_FLAG) out.flags |= CanFrame::kRemote;
  out.dlc = frame.can_dlc > 8 ? 8 : frame.can_dlc;
  std::memcpy(out.data, frame.data, 8);
  return out;
}

bool is_bus_off_error(const CanFrame& frame) noexcept { return frame.error() && (frame.id & CAN_ERR_BUSOFF) != 0; }

bool bus_off_after(bool bus_off, const CanFrame& frame) noexcept {
  if (is_bus_off_error(frame)) return true;
  if (bus_off && frame.error() && (frame.id & CAN_ERR_RESTARTED) != 0) return false;
  return bus_off;
}

namespace {

[[noreturn]] void fail(const std::string& interface_name, const std::string& reason, int error) {
  throw ConfigError("SocketCanTransport.interface '" + interface_name + "': " + reason +
                    (error != 0 ? std::string(" (") + std::strerror(error) + ")" : std::string()) +
                    "; bring it up with: ip link set " + interface_name + " up type can bitrate 1000000");
}

}  // namespace

SocketCanTransport::SocketCanTransport(const std::string& interface_name) : interface_(interface_name) {
  if (interface_name.empty() || interface_name.size() >= IFNAMSIZ)
    fail(interface_name, "must be 1 to " + std::to_string(IFNAMSIZ - 1) + " characters", 0);
  const unsigned index = if_nametoindex(interface_name.c_str());
  if (index == 0) fail(interface_name, "no such network interface", errno);
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) fail(interface_name, "cannot open a CAN_RAW socket (is the can-raw kernel module loaded?)", errno);
  const can_err_mask_t errors = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED;
  ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof(errors));
  struct sockaddr_can address;
  std::memset(&address, 0, sizeof(address));
  address.can_family = AF_CAN;
  address.can_ifindex = static_cast<int>(index);
  if (::bind(fd_, reinterpret_cast<struct sockaddr*>(&address), sizeof(address)) != 0) {
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    fail(interface_name, "is not a CAN interface or cannot be bound", error);
  }
}

SocketCanTransport::~SocketCanTransport() {
  if (fd_ >= 0) ::close(fd_);
}

CanStatus SocketCanTransport::send(const CanFrame& frame) noexcept {
  if (bus_off_) return CanStatus::kBusOff;
  const struct can_frame raw = to_socketcan(frame);
  const ssize_t n = ::write(fd_, &raw, sizeof(raw));
  if (n == static_cast<ssize_t>(sizeof(raw))) return CanStatus::kOk;
  if (n < 0 && errno == ENETDOWN) {
    bus_off_ = true;
    return CanStatus::kBusOff;
  }
  return CanStatus::kError;  // ENOBUFS: the transmit queue is full
}

CanStatus SocketCanTransport::receive(CanFrame& frame) noexcept {
  // While bus-off, read on (and drop) until the restart frame or an empty queue.
  for (;;) {
    struct can_frame raw;
    const ssize_t n = ::read(fd_, &raw, sizeof(raw));
    if (n < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK) return CanStatus::kError;
      return bus_off_ ? CanStatus::kBusOff : CanStatus::kEmpty;
    }
    if (n != static_cast<ssize_t>(sizeof(raw))) return CanStatus::kError;
    frame = from_socketcan(raw);
    const bool was_bus_off = bus_off_;
    bus_off_ = bus_off_after(bus_off_, frame);
    if (bus_off_ && !was_bus_off) return CanStatus::kBusOff;
    if (!was_bus_off) return CanStatus::kOk;
  }
}

CanStatus SocketCanTransport::wait_readable(double timeout_s) noexcept {
  struct pollfd p;
  p.fd = fd_;
  p.events = POLLIN;
  p.revents = 0;
  const int timeout_ms = timeout_s <= 0.0 ? 0 : static_cast<int>(std::ceil(timeout_s * 1000.0));
  const int r = ::poll(&p, 1, timeout_ms);
  if (r > 0) return CanStatus::kOk;
  return r == 0 ? CanStatus::kEmpty : CanStatus::kError;
}

}  // namespace freewrist
