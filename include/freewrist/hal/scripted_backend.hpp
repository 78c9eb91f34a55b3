// A backend with no hardware behind it: read() returns a state the owner
// scripts, write() records the command, and read/write failures can be
// switched on. For dry runs of the controller, benchmarks of its tick, and
// tests that need exact control of what the controller sees.
#pragma once

#include "freewrist/hal/joint_backend.hpp"

namespace freewrist {

class ScriptedBackend final : public JointBackend {
 public:
  /// Starts at the nominal pose, at rest, brakes engaged.
  ScriptedBackend();

  /// What the next reads return (stamp and brake feedback are filled in by read).
  JointState scripted_state;
  /// The drive velocity reported: the difference of successive scripted
  /// positions (as a drive differentiates its encoder); false: scripted_state.qd_active.
  bool derive_velocity = true;
  bool fail_reads = false;
  bool fail_writes = false;

  const JointCommand& last_command() const noexcept { return last_command_; }
  bool brakes_engaged() const noexcept { return brakes_; }
  unsigned long writes() const noexcept { return writes_; }
  /// Back to the nominal state, with reads and writes working.
  void heal();

 protected:
  bool on_configure() override { return true; }
  bool on_activate() override { return true; }
  bool on_deactivate() override;
  bool on_recover() override { return true; }
  void on_error() noexcept override;
  bool do_read(double t_s, JointState& state) noexcept override;
  bool do_write(double t_s, const JointCommand& command) noexcept override;
  bool do_set_brakes(bool engaged) noexcept override;

 private:
  JointCommand last_command_;
  Eigen::Vector3d q_previous_ = Eigen::Vector3d::Zero();
  double t_previous_ = 0.0;
  bool has_previous_ = false;
  bool brakes_ = true;
  unsigned long writes_ = 0;
};

}  // namespace freewrist
