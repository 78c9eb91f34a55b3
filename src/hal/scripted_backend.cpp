#include "freewrist/hal/scripted_backend.hpp"

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

ScriptedBackend::ScriptedBackend() { heal(); }

void ScriptedBackend::heal() {
  scripted_state = JointState{};
  scripted_state.q_active = NominalPose::active_joints_rad();
  scripted_state.q_passive = NominalPose::joints_rad().tail<3>();
  fail_reads = false;
  fail_writes = false;
  has_previous_ = false;
}

bool ScriptedBackend::on_deactivate() {
  brakes_ = true;
  last_command_.tau_active.setZero();
  return true;
}

void ScriptedBackend::on_error() noexcept {
  brakes_ = true;
  last_command_.tau_active.setZero();
}

bool ScriptedBackend::do_read(double t_s, JointState& state) noexcept {
  if (fail_reads) return false;
  state = scripted_state;
  state.stamp_s = t_s;
  if (derive_velocity) {
    const bool valid = has_previous_ && t_s > t_previous_ && scripted_state.q_active.allFinite();
    state.qd_active = valid ? Eigen::Vector3d((scripted_state.q_active - q_previous_) / (t_s - t_previous_))
                            : Eigen::Vector3d::Zero();
    if (scripted_state.q_active.allFinite()) {
      q_previous_ = scripted_state.q_active;
      t_previous_ = t_s;
      has_previous_ = true;
    }
  }
  state.brakes_engaged = brakes_;
  return true;
}

bool ScriptedBackend::do_write(double, const JointCommand& command) noexcept {
  ++writes_;
  last_command_ = command;
  return !fail_writes;
}

bool ScriptedBackend::do_set_brakes(bool engaged) noexcept {
  brakes_ = engaged;
  return true;
}

}  // namespace freewrist
