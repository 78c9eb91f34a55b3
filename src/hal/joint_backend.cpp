#include "freewrist/hal/joint_backend.hpp"

namespace freewrist {

const char* to_string(HalStatus status) {
  switch (status) {
    case HalStatus::kOk: return "ok";
    case HalStatus::kNotReady: return "not_ready";
    case HalStatus::kError: return "error";
  }
  return "unknown";
}

const char* to_string(LifecycleState state) {
  switch (state) {
    case LifecycleState::kUnconfigured: return "unconfigured";
    case LifecycleState::kInactive: return "inactive";
    case LifecycleState::kActive: return "active";
    case LifecycleState::kError: return "error";
  }
  return "unknown";
}

HalStatus JointBackend::configure() {
  if (state_ != LifecycleState::kUnconfigured) return HalStatus::kNotReady;
  if (!on_configure()) {
    enter_error();
    return HalStatus::kError;
  }
  state_ = LifecycleState::kInactive;
  return HalStatus::kOk;
}

HalStatus JointBackend::activate() {
  if (state_ == LifecycleState::kActive) return HalStatus::kOk;
  if (state_ != LifecycleState::kInactive) return HalStatus::kNotReady;
  if (!on_activate()) {
    enter_error();
    return HalStatus::kError;
  }
  state_ = LifecycleState::kActive;
  return HalStatus::kOk;
}

HalStatus JointBackend::deactivate() {
  if (state_ == LifecycleState::kInactive) return HalStatus::kOk;
  if (state_ != LifecycleState::kActive) return HalStatus::kNotReady;
  if (!on_deactivate()) {
    enter_error();
    return HalStatus::kError;
  }
  state_ = LifecycleState::kInactive;
  return HalStatus::kOk;
}

HalStatus JointBackend::recover() {
  if (state_ != LifecycleState::kError) return HalStatus::kNotReady;
  if (!on_recover()) return HalStatus::kError;
  state_ = LifecycleState::kInactive;
  return HalStatus::kOk;
}

void JointBackend::signal_error() noexcept { enter_error(); }

void JointBackend::enter_error() noexcept {
  state_ = LifecycleState::kError;
  on_error();
}

HalStatus JointBackend::read(double t_s, JointState& state) noexcept {
  if (state_ != LifecycleState::kInactive && state_ != LifecycleState::kActive) return HalStatus::kNotReady;
  if (!do_read(t_s, state)) {
    enter_error();
    return HalStatus::kError;
  }
  state.sequence = ++read_sequence_;
  return HalStatus::kOk;
}

HalStatus JointBackend::write(double t_s, const JointCommand& command) noexcept {
  if (state_ != LifecycleState::kActive) return HalStatus::kNotReady;
  if (!do_write(t_s, command)) {
    enter_error();
    return HalStatus::kError;
  }
  return HalStatus::kOk;
}

HalStatus JointBackend::set_brakes(bool engaged) noexcept {
  if (!engaged && state_ != LifecycleState::kActive) return HalStatus::kNotReady;
  if (!do_set_brakes(engaged)) {
    enter_error();
    return HalStatus::kError;
  }
  return HalStatus::kOk;
}

}  // namespace freewrist
