// The simulated Apollo behind the JointBackend interface: rigid-body dynamics
// of the three motorised joints carrying the wrist and probe (KDL dynamics),
// motor saturation, viscous and Coulomb friction, brakes, encoder
// quantization and noise, an external force at W, and a passive wrist whose
// angles come from a pluggable WristEnvironment.
//
// Time is driven by the caller: read(t) integrates the physics from the
// previous read to t (in steps of at most physics_step_s) under the torque of
// the last write, then samples the encoders.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <random>

#include <Eigen/Core>

#include "freewrist/hal/joint_backend.hpp"
#include "freewrist/kinematics/kinematics.hpp"
#include "freewrist/model/apollo_model.hpp"
#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/fault_injection.hpp"

namespace freewrist {

struct SimBackendConfig {
  /// The "true" robot. It may differ from the controller's model, to test
  /// robustness to model error.
  ApolloModel plant_model;
  /// Largest integration step (semi-implicit Euler, friction solved implicitly).
  double physics_step_s = 1e-3;
  /// Longest interval one read() integrates: a read further ahead fails (a
  /// read error, which the supervisor latches) instead of integrating for
  /// hours with the caller blocked. In (0, 3600] s.
  double max_read_interval_s = 10.0;
  Eigen::Vector3d viscous_friction_nm_s_rad = Eigen::Vector3d::Constant(0.3);
  Eigen::Vector3d coulomb_friction_nm = Eigen::Vector3d::Constant(0.05);
  /// Static holding torque of each brake.
  Eigen::Vector3d brake_holding_torque_nm = Eigen::Vector3d(30.0, 40.0, 30.0);
  /// The motorised joints' mechanical stops, at the plant model's
  /// joint_limits: a stiff spring and a damper that act only past the limit
  /// (both implicit in the velocity step, with the friction). The arm falling
  /// onto a stop under 3 N m goes about 1 mrad past it; a static 7 N m holds
  /// it 0.07 mrad past.
  double joint_stop_stiffness_nm_rad = 1e5;
  double joint_stop_damping_nm_s_rad = 100.0;
  bool quantize_encoders = true;
  /// Gaussian encoder noise, in counts (0 = none), seeded for reproducibility.
  double encoder_noise_std_counts = 0.0;
  std::uint64_t noise_seed = 1;
  Vector6d initial_joints_rad = NominalPose::joints_rad();

  /// Throws ConfigError naming the first invalid field.
  void validate() const;
};

/// Simulated time is kept within +-kMaxSimTimeS: beyond it a 1 ms step no
/// longer advances a double's clock (a read there fails).
inline constexpr double kMaxSimTimeS = 1e9;

class SimBackend final : public JointBackend {
 public:
  /// environment == nullptr: free space, holding the initial probe axis.
  explicit SimBackend(const SimBackendConfig& config, std::shared_ptr<WristEnvironment> environment = nullptr);

  const SimBackendConfig& config() const { return config_; }

  /// A force on the robot at W in the base frame (the clinician's push, a
  /// hand), added to the environment's; holds until changed.
  void set_external_wrist_force(const Eigen::Vector3d& O_force_n) noexcept;
  const Eigen::Vector3d& external_wrist_force() const noexcept { return O_external_force_; }

  /// Faults to inject, scripted in time (configuration time; see fault_injection.hpp).
  void inject(const InjectedFault& fault) { faults_.add(fault); }
  void clear_injected_faults() noexcept { faults_.clear(); }
  const FaultSchedule& injected_faults() const noexcept { return faults_; }

  /// Replace the environment (configuration time).
  void set_environment(std::shared_ptr<WristEnvironment> environment);

  /// Restarts the physics at rest at the given joints (configuration time).
  /// Throws ConfigError if the passive angles do not match the environment's
  /// reachable axes or the input is non-finite.
  void reset(const Vector6d& joints_rad);

  // Ground truth, for tests and experiments (not visible to a controller).
  const Eigen::Vector3d& true_q_active() const { return q_; }
  const Eigen::Vector3d& true_qd_active() const { return qd_; }
  const Eigen::Vector3d& true_q_passive() const { return q_passive_; }
  Eigen::Vector3d true_wrist_position();
  Eigen::Vector3d true_tip_position();
  const Eigen::Vector3d& applied_torque() const { return tau_applied_; }
  bool brakes_engaged() const { return brakes_engaged_; }
  double sim_time() const { return t_; }
  /// Environment solves that did not report kOk since the last reset, and the last status.
  std::uint64_t environment_failures() const { return environment_failures_; }
  EnvironmentStatus last_environment_status() const { return last_environment_status_; }
  /// Passive-wrist solves that hit the border of the reachable axes.
  std::uint64_t wrist_limit_hits() const { return wrist_limit_hits_; }
  /// Integration steps in which a motorised joint was past its stop (since the last reset).
  std::uint64_t joint_stop_hits() const { return joint_stop_hits_; }

 protected:
  bool on_configure() override;
  bool on_activate() override;
  bool on_deactivate() override;
  bool on_recover() override;
  void on_error() noexcept override;
  bool do_read(double t_s, JointState& state) noexcept override;
  bool do_write(double t_s, const JointCommand& command) noexcept override;
  bool do_set_brakes(bool engaged) noexcept override;

 private:
  void integrate_step(double h) noexcept;
  void update_wrist_from_environment() noexcept;
  double measure(double angle, int joint_index) noexcept;
  void apply_encoder_faults(double t_s, JointState& state) noexcept;
  bool fault_active(InjectedFaultType type, double t_s) const noexcept;

  SimBackendConfig config_;
  Kinematics plant_;
  std::shared_ptr<WristEnvironment> environment_;
  // true state
  double t_ = 0.0;
  bool time_started_ = false;
  Eigen::Vector3d q_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d qd_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d q_passive_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_axis_ = Eigen::Vector3d::UnitX();
  Eigen::Vector3d O_environment_force_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_external_force_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d tau_command_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d tau_applied_ = Eigen::Vector3d::Zero();
  bool brakes_engaged_ = true;
  // encoder side
  Eigen::Vector3d q_measured_previous_ = Eigen::Vector3d::Zero();
  double t_measured_previous_ = 0.0;
  bool has_previous_measure_ = false;
  std::array<double, kNumJoints> encoder_resolution_rad_{};  // from the plant model, at construction
  std::mt19937_64 noise_rng_;
  std::normal_distribution<double> noise_;
  std::uint64_t environment_failures_ = 0;
  EnvironmentStatus last_environment_status_ = EnvironmentStatus::kOk;
  std::uint64_t wrist_limit_hits_ = 0;
  std::uint64_t joint_stop_hits_ = 0;
  FaultSchedule faults_;
  std::array<double, kNumJoints> stuck_reading_{};
  std::array<bool, kNumJoints> stuck_captured_{};
  bool brakes_requested_ = true;  // what the controller asked (a failed brake ignores it)
};

}  // namespace freewrist
