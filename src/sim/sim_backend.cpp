#include "freewrist/sim/sim_backend.hpp"

#include <cmath>
#include <sstream>
#include <string>

#include <Eigen/Cholesky>

#include "freewrist/control/supervisor.hpp"  // kJointRangeMarginRad

namespace freewrist {
namespace {

void require(bool ok, const std::string& field, const std::string& reason) {
  if (!ok) throw ConfigError("SimBackendConfig." + field + ": " + reason);
}

constexpr int kFrictionIterations = 12;

// The plant cannot be past its stops by more than the monitor's margin: a state out there is no pose
// at all (an encoder one turn off is simulated by an injected ENCODER_JUMP, not by the state).
void require_within_stops(const Vector6d& joints_rad, const ApolloModel& model, const std::string& field) {
  for (int j = 0; j < kNumJoints; ++j) {
    const JointLimits& limits = model.joint_limits[static_cast<std::size_t>(j)];
    const double q = joints_rad[j];
    if (q >= limits.position_min_rad - kJointRangeMarginRad && q <= limits.position_max_rad + kJointRangeMarginRad)
      continue;
    std::ostringstream message;
    message << field << "[" << j << "]: " << q << " rad is outside joint " << j << "'s range ["
            << limits.position_min_rad << ", " << limits.position_max_rad << "] rad (+-" << kJointRangeMarginRad
            << " rad)";
    throw ConfigError(message.str());
  }
}

}  // namespace

void SimBackendConfig::validate() const {
  plant_model.validate();
  require(std::isfinite(physics_step_s) && physics_step_s > 0.0 && physics_step_s <= 0.01, "physics_step_s",
          "must be in (0, 0.01] s");
  require(max_read_interval_s > 0.0 && max_read_interval_s <= 3600.0, "max_read_interval_s", "must be in (0, 3600] s");
  require(viscous_friction_nm_s_rad.allFinite() && viscous_friction_nm_s_rad.minCoeff() >= 0.0,
          "viscous_friction_nm_s_rad", "must be finite and >= 0");
  require(coulomb_friction_nm.allFinite() && coulomb_friction_nm.minCoeff() >= 0.0, "coulomb_friction_nm",
          "must be finite and >= 0");
  require(brake_holding_torque_nm.allFinite() && brake_holding_torque_nm.minCoeff() >= 0.0,
          "brake_holding_torque_nm", "must be finite and >= 0");
  require(std::isfinite(joint_stop_stiffness_nm_rad) && joint_stop_stiffness_nm_rad > 0.0 &&
              joint_stop_stiffness_nm_rad <= 1e6,
          "joint_stop_stiffness_nm_rad", "must be in (0, 1e6] N m/rad");
  require(std::isfinite(joint_stop_damping_nm_s_rad) && joint_stop_damping_nm_s_rad >= 0.0 &&
              joint_stop_damping_nm_s_rad <= 1e5,
          "joint_stop_damping_nm_s_rad", "must be in [0, 1e5] N m s/rad");
  require(std::isfinite(encoder_noise_std_counts) && encoder_noise_std_counts >= 0.0, "encoder_noise_std_counts",
          "must be finite and >= 0");
  require(initial_joints_rad.allFinite(), "initial_joints_rad", "must be finite");
  require_within_stops(initial_joints_rad, plant_model, "SimBackendConfig.initial_joints_rad");
}

SimBackend::SimBackend(const SimBackendConfig& config, std::shared_ptr<WristEnvironment> environment)
    : config_(config), plant_(config.plant_model), noise_rng_(config.noise_seed), noise_(0.0, 1.0) {
  config_.validate();
  for (int j = 0; j < kNumJoints; ++j)
    encoder_resolution_rad_[static_cast<std::size_t>(j)] = config_.plant_model.encoder_resolution_rad(j);
  if (!environment) {
    Kinematics& k = plant_;
    environment = std::make_shared<FreeSpaceEnvironment>(k.probe_axis(config_.initial_joints_rad));
  }
  environment_ = std::move(environment);
  reset(config_.initial_joints_rad);
}

void SimBackend::set_environment(std::shared_ptr<WristEnvironment> environment) {
  if (!environment) throw ConfigError("SimBackend.environment: must not be null");
  environment_ = std::move(environment);
  Vector6d joints;
  joints << q_, q_passive_;
  reset(joints);
}

void SimBackend::reset(const Vector6d& joints_rad) {
  if (!joints_rad.allFinite()) throw ConfigError("SimBackend.reset: joints must be finite");
  require_within_stops(joints_rad, config_.plant_model, "SimBackend.reset: joints_rad");
  q_ = joints_rad.head<3>();
  qd_.setZero();
  q_passive_ = joints_rad.tail<3>();
  O_axis_ = plant_.probe_axis(joints_rad);
  tau_command_.setZero();
  tau_applied_.setZero();
  has_previous_measure_ = false;
  environment_failures_ = 0;
  wrist_limit_hits_ = 0;
  joint_stop_hits_ = 0;
  environment_->reset();
  update_wrist_from_environment();
  if (last_environment_status_ == EnvironmentStatus::kInvalidInput)
    throw ConfigError("SimBackend.reset: the environment rejects this pose");
}

void SimBackend::set_external_wrist_force(const Eigen::Vector3d& O_force_n) noexcept { O_external_force_ = O_force_n; }

Eigen::Vector3d SimBackend::true_wrist_position() { return plant_.wrist_position(q_); }

Eigen::Vector3d SimBackend::true_tip_position() {
  Vector6d joints;
  joints << q_, q_passive_;
  return plant_.tip_position(joints);
}

bool SimBackend::on_configure() { return true; }
bool SimBackend::on_activate() { return true; }
bool SimBackend::on_deactivate() {
  tau_command_.setZero();
  return do_set_brakes(true);
}
bool SimBackend::on_recover() { return true; }
void SimBackend::on_error() noexcept {
  tau_command_.setZero();
  do_set_brakes(true);
}

bool SimBackend::fault_active(InjectedFaultType type, double t_s) const noexcept {
  for (std::size_t i = 0; i < faults_.size(); ++i)
    if (faults_[i].type == type && faults_[i].active(t_s)) return true;
  return false;
}

bool SimBackend::do_set_brakes(bool engaged) noexcept {
  brakes_requested_ = engaged;
  // A failed brake does not engage; the feedback (JointState::brakes_engaged) tells the truth.
  if (engaged && fault_active(InjectedFaultType::kBrakeFailure, t_)) return true;
  brakes_engaged_ = engaged;
  return true;
}

bool SimBackend::do_write(double t_s, const JointCommand& command) noexcept {
  if (fault_active(InjectedFaultType::kWriteError, t_s)) return false;
  // A drive refuses a non-finite set-point; the supervisor never sends one.
  if (!command.tau_active.allFinite()) return false;
  tau_command_ = command.tau_active;
  return true;
}

void SimBackend::update_wrist_from_environment() noexcept {
  const Eigen::Vector3d O_W = plant_.wrist_position(q_);
  EnvironmentSample sample;
  sample.O_probe_axis = O_axis_;
  const EnvironmentStatus status = environment_->evaluate(t_, O_W, O_axis_, sample);
  last_environment_status_ = status;
  if (status != EnvironmentStatus::kOk) {
    ++environment_failures_;
    if (status == EnvironmentStatus::kInvalidInput || !sample.O_probe_axis.allFinite() ||
        !sample.O_force_on_wrist_n.allFinite())
      return;  // keep the last good axis and force
  }
  O_environment_force_ = sample.O_force_on_wrist_n;
  Eigen::Vector3d q_passive_new;
  const WristIkStatus ik = plant_.passive_angles_for_axis(q_, sample.O_probe_axis, q_passive_, q_passive_new);
  if (ik == WristIkStatus::kInvalidInput) return;
  if (ik == WristIkStatus::kUnreachable) ++wrist_limit_hits_;
  q_passive_ = q_passive_new;
  Vector6d joints;
  joints << q_, q_passive_;
  O_axis_ = plant_.probe_axis(joints);
}

void SimBackend::integrate_step(double h) noexcept {
  const JointLimits* limits = config_.plant_model.joint_limits.data();
  // A brake whose failure has ended engages if the controller still wants it.
  if (brakes_requested_ && !brakes_engaged_ && !fault_active(InjectedFaultType::kBrakeFailure, t_)) brakes_engaged_ = true;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    double limit = limits[i].torque_max_nm;
    for (std::size_t f = 0; f < faults_.size(); ++f) {
      const InjectedFault& fault = faults_[f];
      if (fault.type == InjectedFaultType::kTorqueDerating && fault.applies_to(i) && fault.active(t_))
        limit = std::min(limit, fault.magnitude);
    }
    tau_applied_(i) = lifecycle_state() == LifecycleState::kActive
                          ? std::max(-limit, std::min(limit, tau_command_(i)))
                          : 0.0;
  }
  // M, C qd + g and J_W from one pass over the arm (Kinematics::dynamics).
  ArmDynamics dynamics;
  plant_.dynamics(q_, qd_, dynamics);
  const Eigen::Matrix3d& M = dynamics.mass_matrix;
  Eigen::Vector3d tau_other =
      tau_applied_ - dynamics.bias_torque +
      dynamics.wrist_jacobian.transpose() * (O_environment_force_ + O_external_force_);
  // Mechanical stops past the limit: a spring and a damper, both implicit in
  // the velocity step (the spring at q + h v), so that a stiff stop is stable.
  Eigen::Vector3d stop_damping = Eigen::Vector3d::Zero();
  bool at_stop = false;
  for (int i = 0; i < kNumActiveJoints; ++i) {
    const double past_max = q_(i) - limits[i].position_max_rad;
    const double past_min = q_(i) - limits[i].position_min_rad;
    const double penetration = past_max > 0.0 ? past_max : (past_min < 0.0 ? past_min : 0.0);
    if (penetration != 0.0) {
      tau_other(i) -= config_.joint_stop_stiffness_nm_rad * penetration;
      stop_damping(i) = config_.joint_stop_damping_nm_s_rad + config_.joint_stop_stiffness_nm_rad * h;
      at_stop = true;
    }
  }
  if (at_stop) ++joint_stop_hits_;

  // Implicit velocity step with set-valued (Coulomb + brake) friction:
  // (M/h + B) v = M qd / h + tau_other + tau_f, |tau_f,i| <= c_i, tau_f opposes v.
  // Solved by projected Gauss-Seidel (A is symmetric positive definite).
  Eigen::Matrix3d A = M / h;
  A.diagonal() += config_.viscous_friction_nm_s_rad + stop_damping;
  const Eigen::Vector3d rhs = M * qd_ / h + tau_other;
  Eigen::Vector3d capacity = config_.coulomb_friction_nm;
  if (brakes_engaged_) capacity += config_.brake_holding_torque_nm;
  Eigen::Vector3d v = A.ldlt().solve(rhs);  // friction-free guess
  for (int iteration = 0; iteration < kFrictionIterations; ++iteration) {
    for (int i = 0; i < kNumActiveJoints; ++i) {
      const double r = rhs(i) - A.row(i).dot(v) + A(i, i) * v(i);
      if (std::abs(r) <= capacity(i)) {
        v(i) = 0.0;
      } else {
        v(i) = (r - std::copysign(capacity(i), r)) / A(i, i);
      }
    }
  }
  qd_ = v;
  q_ += h * qd_;
  t_ += h;
  update_wrist_from_environment();
}

double SimBackend::measure(double angle, int joint_index) noexcept {
  const double resolution = encoder_resolution_rad_[static_cast<std::size_t>(joint_index)];
  double counts = angle / resolution;
  if (config_.encoder_noise_std_counts > 0.0) counts += config_.encoder_noise_std_counts * noise_(noise_rng_);
  if (config_.quantize_encoders) counts = std::round(counts);
  return counts * resolution;
}

void SimBackend::apply_encoder_faults(double t_s, JointState& state) noexcept {
  for (int j = 0; j < kNumJoints; ++j) {
    double& reading = j < kNumActiveJoints ? state.q_active(j) : state.q_passive(j - kNumActiveJoints);
    bool stuck = false;
    for (std::size_t f = 0; f < faults_.size(); ++f) {
      const InjectedFault& fault = faults_[f];
      if (!fault.applies_to(j) || !fault.active(t_s)) continue;
      switch (fault.type) {
        case InjectedFaultType::kEncoderDropout: reading = 0.0; break;
        case InjectedFaultType::kEncoderJump: reading += fault.magnitude; break;
        case InjectedFaultType::kEncoderNoiseBurst: reading += fault.magnitude * noise_(noise_rng_); break;
        case InjectedFaultType::kEncoderStuck:
          stuck = true;
          if (!stuck_captured_[j]) {
            stuck_reading_[j] = reading;
            stuck_captured_[j] = true;
          }
          reading = stuck_reading_[j];
          break;
        default: break;
      }
    }
    if (!stuck) stuck_captured_[j] = false;
  }
}

bool SimBackend::do_read(double t_s, JointState& state) noexcept {
  if (!(std::abs(t_s) <= kMaxSimTimeS)) return false;  // NaN, Inf, or where 1 ms steps no longer add up
  if (fault_active(InjectedFaultType::kReadError, t_s)) return false;
  if (!time_started_) {
    t_ = t_s;
    time_started_ = true;
  }
  if (t_s < t_ - 1e-12) return false;                         // time runs forward only
  if (t_s - t_ > config_.max_read_interval_s) return false;  // bounded work per read
  const double h_max = config_.physics_step_s;
  while (t_s - t_ > 1e-12) {
    const double remaining = t_s - t_;
    // Equal steps of at most h_max across the interval.
    const double steps = std::ceil(remaining / h_max - 1e-9);
    integrate_step(remaining / steps);
  }
  t_ = t_s;
  state.stamp_s = t_s;
  for (int i = 0; i < kNumActiveJoints; ++i) state.q_active(i) = measure(q_(i), i);
  for (int i = 0; i < kNumPassiveJoints; ++i) state.q_passive(i) = measure(q_passive_(i), kNumActiveJoints + i);
  // Velocity as a drive reports it: the difference of its own (motor-side)
  // encoder readings, taken before the position path's injected faults, so
  // that a failing joint-position signal disagrees with the drive.
  if (has_previous_measure_ && t_s > t_measured_previous_) {
    state.qd_active = (state.q_active - q_measured_previous_) / (t_s - t_measured_previous_);
  } else {
    state.qd_active.setZero();
  }
  q_measured_previous_ = state.q_active;
  apply_encoder_faults(t_s, state);
  t_measured_previous_ = t_s;
  has_previous_measure_ = true;
  state.tau_active = tau_applied_;
  state.brakes_engaged = brakes_engaged_;
  // An encoder reports no infinity: a plant reset to 1e308 rad reads as a failed read, not an OK one.
  return state.q_active.allFinite() && state.q_passive.allFinite() && state.qd_active.allFinite();
}

}  // namespace freewrist
