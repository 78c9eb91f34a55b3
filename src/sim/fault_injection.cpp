#include "freewrist/sim/fault_injection.hpp"

#include <cmath>
#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

const char* to_string(InjectedFaultType type) {
  switch (type) {
    case InjectedFaultType::kEncoderDropout: return "encoder_dropout";
    case InjectedFaultType::kEncoderStuck: return "encoder_stuck";
    case InjectedFaultType::kEncoderJump: return "encoder_jump";
    case InjectedFaultType::kEncoderNoiseBurst: return "encoder_noise_burst";
    case InjectedFaultType::kReadError: return "read_error";
    case InjectedFaultType::kWriteError: return "write_error";
    case InjectedFaultType::kTorqueDerating: return "torque_derating";
    case InjectedFaultType::kBrakeFailure: return "brake_failure";
  }
  return "unknown";
}

void FaultSchedule::add(const InjectedFault& fault) {
  const auto fail = [](const char* field, const char* reason) {
    throw ConfigError(std::string("InjectedFault.") + field + ": " + reason);
  };
  if (size_ == kCapacity) fail("schedule", "full (16 faults at most)");
  if (fault.joint < -1 || fault.joint > 5) fail("joint", "must be -1 (all) or 0..5");
  if (fault.type == InjectedFaultType::kTorqueDerating && fault.joint > 2)
    fail("joint", "torque derating applies to the motorised joints 0..2");
  if (!std::isfinite(fault.t_start_s) || std::isnan(fault.t_end_s) || !(fault.t_end_s > fault.t_start_s))
    fail("t_end_s", "need finite t_start_s < t_end_s");
  if (!std::isfinite(fault.magnitude)) fail("magnitude", "must be finite");
  if ((fault.type == InjectedFaultType::kEncoderNoiseBurst || fault.type == InjectedFaultType::kTorqueDerating) &&
      fault.magnitude < 0.0)
    fail("magnitude", "must be >= 0 for noise and derating");
  faults_[size_++] = fault;
}

}  // namespace freewrist
