// Faults the simulated backend can inject, scripted in time, to prove that
// the supervisor detects each one and reaches its safe output (docs/reliability.md,
// docs/reliability.md). The schedule is set at configuration time and held
// in a fixed-capacity array: applying it in read/write allocates nothing.
#pragma once

#include <array>
#include <cstddef>

namespace freewrist {

enum class InjectedFaultType : int {
  kEncoderDropout = 0,    // the encoder reads 0 counts (a broken line)
  kEncoderStuck = 1,      // the reading freezes at its value at the start
  kEncoderJump = 2,       // the reading is offset by `magnitude` rad from the start
  kEncoderNoiseBurst = 3, // Gaussian noise of std `magnitude` rad on the reading
  kReadError = 4,         // read() returns ERROR
  kWriteError = 5,        // write() returns ERROR
  kTorqueDerating = 6,    // the drive delivers at most `magnitude` N m (a stalled or overheated motor)
  kBrakeFailure = 7,      // the brakes do not engage when asked (feedback says so)
};

const char* to_string(InjectedFaultType type);

struct InjectedFault {
  InjectedFaultType type = InjectedFaultType::kReadError;
  /// Joint 0..5 (encoder faults: 0-2 motors, 3-5 wrist; derating: 0-2); -1 = every joint.
  int joint = -1;
  double t_start_s = 0.0;
  double t_end_s = 1e300;  // active while t_start <= t < t_end
  double magnitude = 0.0;

  bool active(double t_s) const noexcept { return t_s >= t_start_s && t_s < t_end_s; }
  bool applies_to(int j) const noexcept { return joint < 0 || joint == j; }
};

/// A fixed-capacity schedule of injected faults.
class FaultSchedule {
 public:
  static constexpr std::size_t kCapacity = 16;
  /// Throws ConfigError when full or for an invalid fault (joint, times, magnitude).
  void add(const InjectedFault& fault);
  void clear() noexcept { size_ = 0; }
  std::size_t size() const noexcept { return size_; }
  const InjectedFault& operator[](std::size_t i) const noexcept { return faults_[i]; }

 private:
  std::array<InjectedFault, kCapacity> faults_{};
  std::size_t size_ = 0;
};

}  // namespace freewrist
