// A CAN frame and the transport the CiA 402 backend talks through.
//
// CanTransport is the one seam between the CANopen stack and the wire:
// SocketCanTransport (Linux CAN_RAW) on a robot, InProcessCanPort (a
// deterministic in-process bus, no threads) in tests and simulation.
// send() and receive() are real-time calls: they never block, never
// allocate, never throw. wait_readable() is for configuration time only.
#pragma once

#include <cstdint>

namespace freewrist {

/// A classic CAN 2.0 frame (at most 8 data bytes). The id is 11-bit unless
/// kExtended is set (CANopen uses 11-bit identifiers only).
struct CanFrame {
  static constexpr std::uint8_t kExtended = 0x01;  // 29-bit identifier
  static constexpr std::uint8_t kRemote = 0x02;    // remote transmission request
  static constexpr std::uint8_t kError = 0x04;     // an error frame reported by the controller

  std::uint32_t id = 0;
  std::uint8_t dlc = 0;
  std::uint8_t flags = 0;
  std::uint8_t data[8] = {0, 0, 0, 0, 0, 0, 0, 0};

  bool extended() const noexcept { return (flags & kExtended) != 0; }
  bool remote() const noexcept { return (flags & kRemote) != 0; }
  bool error() const noexcept { return (flags & kError) != 0; }
};

bool operator==(const CanFrame& a, const CanFrame& b) noexcept;
inline bool operator!=(const CanFrame& a, const CanFrame& b) noexcept { return !(a == b); }

enum class CanStatus : int {
  kOk = 0,
  kEmpty = 1,   // receive: nothing pending (not an error)
  kBusOff = 2,  // the controller left the bus: nothing goes out or comes in
  kError = 3,   // any other failure (queue overflow, socket error)
};

const char* to_string(CanStatus status);

class CanTransport {
 public:
  virtual ~CanTransport() = default;
  CanTransport() = default;
  CanTransport(const CanTransport&) = delete;
  CanTransport& operator=(const CanTransport&) = delete;

  /// Queue one frame for transmission. Never blocks.
  virtual CanStatus send(const CanFrame& frame) noexcept = 0;
  /// Take the oldest received frame, or kEmpty at once.
  virtual CanStatus receive(CanFrame& frame) noexcept = 0;
  /// Configuration time only: wait until a frame can be received (kOk) or
  /// timeout_s has passed (kEmpty). A simulated transport, whose peers answer
  /// within send(), returns at once.
  virtual CanStatus wait_readable(double timeout_s) noexcept = 0;
  /// Human-readable name for messages ("can0", "in-process").
  virtual const char* name() const noexcept = 0;
};

// Little-endian field access (CANopen is little-endian on the wire).
inline void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF);
}
inline std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline std::int16_t get_i16(const std::uint8_t* p) noexcept { return static_cast<std::int16_t>(get_u16(p)); }
inline std::int32_t get_i32(const std::uint8_t* p) noexcept { return static_cast<std::int32_t>(get_u32(p)); }

}  // namespace freewrist
