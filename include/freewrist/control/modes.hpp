// The supervisor's operating modes, why it latches FAULT, and the statuses
// its commands and its tick return. Each enum has its table of names beside
// it (named_enum.hpp): a new mode, fault cause or status is one enum value
// and one table row here; to_string() and the Python enums follow.
#pragma once

#include "freewrist/control/named_enum.hpp"

namespace freewrist {

enum class Mode : int {
  kDisabled = 0,
  kFree = 1,        // gravity compensation only: the clinician moves the probe
  kLocked = 2,      // impedance at W around the captured set-point
  kAdjustment = 3,  // the robot moves W itself along a smooth set-point
  kFault = 4,
};

inline constexpr NamedValue<Mode> kModeNames[] = {
    {Mode::kDisabled, "DISABLED", "nothing commanded, brakes on"},
    {Mode::kFree, "FREE", "gravity compensation only: the clinician moves the probe"},
    {Mode::kLocked, "LOCKED", "impedance at W around the captured set-point"},
    {Mode::kAdjustment, "ADJUSTMENT", "the robot moves W itself along a smooth set-point"},
    {Mode::kFault, "FAULT", "latched: brakes on, zero torque until recover()"},
};

enum class FaultCause : int {
  kNone = 0,
  kBackendReadError = 1,
  kBackendWriteError = 2,
  kNonFiniteState = 3,
  kNonFiniteCommand = 4,
  kClockNotMonotonic = 5,
  kWatchdog = 6,
  kEncoderJump = 7,
  kVelocityLimit = 8,
  kFollowingError = 9,
  kBrakeFailure = 10,
  kEncoderMismatch = 11,
};

inline constexpr NamedValue<FaultCause> kFaultCauseNames[] = {
    {FaultCause::kNone, "none", "no fault"},
    {FaultCause::kBackendReadError, "backend_read_error", "the backend failed a read"},
    {FaultCause::kBackendWriteError, "backend_write_error", "the backend failed a write"},
    {FaultCause::kNonFiniteState, "non_finite_state", "a NaN or Inf in the reading"},
    {FaultCause::kNonFiniteCommand, "non_finite_command", "the law produced NaN or Inf"},
    {FaultCause::kClockNotMonotonic, "clock_not_monotonic", "the tick time did not advance"},
    {FaultCause::kWatchdog, "watchdog", "a tick came too late, or too many overruns in a row"},
    {FaultCause::kEncoderJump, "encoder_jump", "a reading moved more than v_max dt + margin in one tick"},
    {FaultCause::kVelocityLimit, "velocity_limit", "a motorised joint faster than its limit"},
    {FaultCause::kFollowingError, "following_error", "W too far from its set-point (LOCKED, ADJUSTMENT)"},
    {FaultCause::kBrakeFailure, "brake_failure", "the brakes did not report engaged in time"},
    {FaultCause::kEncoderMismatch, "encoder_mismatch",
     "the position readings disagree with the drives' velocity (a stuck signal)"},
};

enum class CommandStatus : int {
  kAccepted = 0,
  kRejectedInFault = 1,
  kRejectedDisabled = 2,
  kRejectedInvalid = 3,
  kBackendError = 4,
  kRejectedNoEstimator = 5,
  kRejectedOutsideWorkspace = 6,
  kRejectedIllConditioned = 7,
  kRejectedStepTooLarge = 8,
  kRejectedJointOutOfRange = 9,
};

inline constexpr NamedValue<CommandStatus> kCommandStatusNames[] = {
    {CommandStatus::kAccepted, "accepted", "done"},
    {CommandStatus::kRejectedInFault, "rejected_in_fault", "in FAULT: recover() first"},
    {CommandStatus::kRejectedDisabled, "rejected_disabled", "DISABLED: enable() first"},
    {CommandStatus::kRejectedInvalid, "rejected_invalid", "not a mode you can request, or a non-finite argument"},
    {CommandStatus::kBackendError, "backend_error", "the backend refused (or threw in) a lifecycle step"},
    {CommandStatus::kRejectedNoEstimator, "rejected_no_estimator", "a tip move needs an attached estimator of J"},
    {CommandStatus::kRejectedOutsideWorkspace, "rejected_outside_workspace",
     "the tip target is outside the workspace (or non-finite)"},
    {CommandStatus::kRejectedIllConditioned, "rejected_ill_conditioned", "J is too ill-conditioned to invert safely"},
    {CommandStatus::kRejectedStepTooLarge, "rejected_step_too_large",
     "J^-1 would send W further than max_wrist_step_m"},
    {CommandStatus::kRejectedJointOutOfRange, "rejected_joint_out_of_range",
     "enable(): a joint reads outside its range (ApolloModel::joint_limits): the encoder is not trusted"},
};

enum class TickStatus : int {
  kOk = 0,
  kLimited = 1,
  kDisabled = 2,
  kFault = 3,
};

inline constexpr NamedValue<TickStatus> kTickStatusNames[] = {
    {TickStatus::kOk, "ok", "the law's torque was written"},
    {TickStatus::kLimited, "limited", "the safety filter saturated or rate-limited the law"},
    {TickStatus::kDisabled, "disabled", "nothing commanded"},
    {TickStatus::kFault, "fault", "in FAULT: the safe output"},
};

static_assert(lists_every_value_in_order(kModeNames), "kModeNames must list every Mode in order");
static_assert(lists_every_value_in_order(kFaultCauseNames), "kFaultCauseNames must list every FaultCause in order");
static_assert(lists_every_value_in_order(kCommandStatusNames), "kCommandStatusNames must list every CommandStatus");
static_assert(lists_every_value_in_order(kTickStatusNames), "kTickStatusNames must list every TickStatus in order");

constexpr const char* to_string(Mode mode) noexcept { return name_in(kModeNames, mode); }
constexpr const char* to_string(FaultCause cause) noexcept { return name_in(kFaultCauseNames, cause); }
constexpr const char* to_string(CommandStatus status) noexcept { return name_in(kCommandStatusNames, status); }
constexpr const char* to_string(TickStatus status) noexcept { return name_in(kTickStatusNames, status); }

}  // namespace freewrist
