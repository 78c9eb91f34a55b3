// The hardware abstraction: one interface for the simulated backend and for
// real motor drivers, shaped like a ros2_control hardware component.
//
// Lifecycle:  UNCONFIGURED --configure--> INACTIVE --activate--> ACTIVE
//             ACTIVE --deactivate--> INACTIVE (brakes on)
//             any --(read/write ERROR, or signal_error)--> ERROR --recover--> INACTIVE
// read() works when INACTIVE or ACTIVE; write() is accepted only when ACTIVE.
// The cycle calls (read, write, set_brakes) allocate nothing and never throw;
// configure() may allocate and may throw ConfigError.
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace freewrist {

enum class HalStatus : int {
  kOk = 0,
  kNotReady = 1,  // the call is not allowed in the current lifecycle state
  kError = 2,     // the hardware failed; the backend is now in ERROR
};

enum class LifecycleState : int {
  kUnconfigured = 0,
  kInactive = 1,
  kActive = 2,
  kError = 3,
};

const char* to_string(HalStatus status);
const char* to_string(LifecycleState state);

/// What one read() returns. Angles in radians, torques in N m.
struct JointState {
  double stamp_s = 0.0;                                   // time of the sample
  Eigen::Vector3d q_active = Eigen::Vector3d::Zero();      // motorised joints 1-3
  Eigen::Vector3d qd_active = Eigen::Vector3d::Zero();     // as the drives report it
  Eigen::Vector3d tau_active = Eigen::Vector3d::Zero();    // torque applied by the motors
  Eigen::Vector3d q_passive = Eigen::Vector3d::Zero();     // wrist encoders, joints 4-6
  bool brakes_engaged = true;                              // brake feedback
  std::uint64_t sequence = 0;                              // increments at each successful read
};

/// What one write() sends: the motor torques of joints 1-3.
struct JointCommand {
  Eigen::Vector3d tau_active = Eigen::Vector3d::Zero();
};

class JointBackend {
 public:
  virtual ~JointBackend() = default;
  JointBackend() = default;
  JointBackend(const JointBackend&) = delete;
  JointBackend& operator=(const JointBackend&) = delete;

  // ---- lifecycle (not real-time) -------------------------------------------------
  HalStatus configure();
  HalStatus activate();
  HalStatus deactivate();
  /// ERROR -> INACTIVE if the hardware agrees (on_recover); brakes stay on.
  HalStatus recover();
  /// Force the ERROR state (e.g. the supervisor's watchdog); brakes on.
  void signal_error() noexcept;
  LifecycleState lifecycle_state() const noexcept { return state_; }

  // ---- cycle (real-time) ---------------------------------------------------------
  /// Samples the hardware at time t. A failure moves the backend to ERROR.
  HalStatus read(double t_s, JointState& state) noexcept;
  /// Sends the command that holds until the next write. Refused unless ACTIVE.
  HalStatus write(double t_s, const JointCommand& command) noexcept;
  /// Engage (true) or release the brakes. Releasing needs ACTIVE; engaging
  /// is always attempted (it is the safe direction).
  HalStatus set_brakes(bool engaged) noexcept;

 protected:
  // Hooks for implementations. Return true on success.
  virtual bool on_configure() = 0;
  virtual bool on_activate() = 0;
  virtual bool on_deactivate() = 0;
  virtual bool on_recover() = 0;
  /// Called on entering ERROR: make the hardware safe (zero torque, brakes).
  virtual void on_error() noexcept = 0;
  virtual bool do_read(double t_s, JointState& state) noexcept = 0;
  virtual bool do_write(double t_s, const JointCommand& command) noexcept = 0;
  virtual bool do_set_brakes(bool engaged) noexcept = 0;

 private:
  void enter_error() noexcept;

  LifecycleState state_ = LifecycleState::kUnconfigured;
  std::uint64_t read_sequence_ = 0;
};

}  // namespace freewrist
