// Gains and limits of the torque loop. Validated at configuration time.
// See docs/control.md for the reasoning behind each default and the
// stability margin they leave against the tissue stiffness range.
#pragma once

#include <Eigen/Core>

#include "freewrist/control/named_enum.hpp"
#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

/// The impedance law at W (Eq. 2 plus damping):
/// f = k_p e_W + k_i * integral(e_W) + k_d (v_setpoint - v_W), tau = tau_grav + J_W^T f.
struct WristImpedanceGains {
  double stiffness_n_m = 300.0;        // k_p: low on purpose, soft for the patient
  double integral_gain_n_m_s = 600.0;  // k_i: removes the static error (time scale k_p/k_i = 0.5 s)
  /// k_d: Eq. 2 has none; on the real robot joint friction supplies it. A PI on
  /// position alone around a mass is not asymptotically stable (Routh: k_d k_p > m k_i).
  double damping_n_s_m = 40.0;
  /// Anti-windup: |k_i * integral| per axis never exceeds this.
  double integral_force_limit_n = 12.0;

  void validate(const char* owner) const;
};

/// Bounds on the moving set-point of W in ADJUSTMENT (never a step).
struct SetpointLimits {
  double max_speed_m_s = 0.02;
  double max_acceleration_m_s2 = 0.1;

  void validate(const char* owner) const;
};

/// How the open loop maps a tip displacement to a goal of W.
enum class OpenLoopModel : int {
  kLinear = 0,      // Eq. 4: W_goal = W_0 + J^-1 (T_d - T_0)
  kRigidProbe = 1,  // the rigid probe turned by J (tip_move_controller.hpp): the exact inverse, by Newton
};

inline constexpr NamedValue<OpenLoopModel> kOpenLoopModelNames[] = {
    {OpenLoopModel::kLinear, "linear", "Eq. 4: W_goal = W_0 + J^-1 (T_d - T_0)"},
    {OpenLoopModel::kRigidProbe, "rigid_probe",
     "T = W + L normalise(u_0 + G dW) with G from J, inverted exactly: the depth lost by pivoting compensated"},
};
static_assert(lists_every_value_in_order(kOpenLoopModelNames), "kOpenLoopModelNames must list every OpenLoopModel");
constexpr const char* to_string(OpenLoopModel model) noexcept { return name_in(kOpenLoopModelNames, model); }

/// The identification motion a tip move may make before it is refused for
/// an ill-conditioned J (or a W step too large): small out-and-back
/// excursions of W along the insertion frame's x, z and y, in ADJUSTMENT,
/// while the estimator runs; then J is checked again.
struct IdentificationConfig {
  /// false: a move J cannot take is refused at once.
  bool enabled = true;
  /// Peak excursion of W's set-point from where it starts (at most 2 mm).
  double amplitude_m = 2e-3;
  /// Peak speed of W's set-point. An estimator learns from samples with
  /// |dW| >= r_eps (0.1 mm per 10 ms: 10 mm/s); ADJUSTMENT's own limit.
  double max_speed_m_s = 0.02;
  /// Out-and-back excursions per axis.
  int cycles = 2;

  /// The longest excursion allowed.
  static constexpr double kMaxAmplitudeM = 2e-3;
  void validate(const char* owner) const;
};

/// Gains and limits of the tip laws (in ControllerConfig).
struct TargetingConfig {
  /// Eq. 18 gains, acting on J^-1 e_T (a W-space error): same scale as LOCKED.
  WristImpedanceGains closed_loop;
  /// The tip set-point of the closed loop: J^-1 multiplies its speed at W
  /// (x4 laterally for a lever arm of -0.25), hence a slow tip.
  SetpointLimits tip_setpoint{0.004, 0.02};
  /// The time a move must stay within tolerance to count as arrived.
  double dwell_s = 0.2;
  /// A move that would take W further than this from where it starts is
  /// refused (J^-1 too large: a tiny J would command a large step).
  double max_wrist_step_m = 0.06;
  /// W further than this from where the move started ends the move
  /// (MoveOutcome kWristTravelLimit, LOCKED there): a wrong J cannot drive
  /// W away. The open loop's goal (J's prediction alone) is held to it and to
  /// max_wrist_step_m, as the move's start was. 25 % above
  /// max_wrist_step_m: the tissue stiffens and the closed loop's path bends,
  /// so W travels further than the linear step J^-1 e_T a move was let
  /// start with (docs/experiments.md, the travel bound's sweep).
  double max_wrist_travel_m = 0.075;
  /// The open loop's model of how W moves T.
  OpenLoopModel open_loop_model = OpenLoopModel::kRigidProbe;
  /// The closed loop adds the tissue's own motion d (JacobianEstimator::
  /// tissue_motion(), when the estimator models it) to W's desired
  /// velocity: v_W,d = J^-1 (v_T,d - v_d). false: feedback only.
  bool tissue_feedforward = true;
  IdentificationConfig identification;
  /// J with a singular value below this is refused (a move does not start).
  double min_singular_value = 0.05;
  /// A closed-loop move under way stops ILL_CONDITIONED only below this
  /// fraction of min_singular_value (hysteresis: J re-estimated at the
  /// threshold does not end a move half-way; the inverse stays clamped at
  /// min_singular_value). The open loop, which trusts J alone, stops at
  /// min_singular_value itself. 1: no hysteresis. The closed loop's commands
  /// stay bounded below the threshold (inverse clamped, W-space error held,
  /// travel bound), so only a J near singular ends it: 0.2.
  double closed_loop_singular_value_ratio = 0.2;
  /// The estimator runs every this many ticks (10 ms at 1 kHz, as the paper).
  int estimator_decimation = 10;
  /// An estimator whose last this-many calls all failed (REJECTED or REVERTED:
  /// it is not keeping its estimate up) is stale: targeting falls back to
  /// fallback_J from that call on, until the first call that does not fail
  /// (UPDATED, or SKIPPED: a sample too small to learn from is no failure).
  int estimator_stale_periods = 3;
  /// The fixed model of the fallback, insertion frame (the paper's fixed RCM).
  Eigen::Matrix3d fallback_J = paper_fixed_rcm_J();

  void validate(const char* owner) const;
};

/// The tick watchdog: the loop must run at its period.
struct WatchdogConfig {
  /// A tick later than this many periods after the previous one is a FAULT.
  double max_tick_interval_periods = 3.0;
  /// A tick is an overrun when it comes more than this fraction of a period late.
  double overrun_tolerance = 0.5;
  /// This many overruns in a row are a FAULT.
  int max_consecutive_overruns = 5;

  void validate(const char* owner) const;
};

/// What the supervisor watches on every tick (each a latched FAULT).
struct MonitorConfig {
  /// A reading that moves more than v_max dt + this in one tick is an encoder jump.
  double encoder_jump_margin_rad = 0.005;
  /// |W_setpoint - W| beyond this in LOCKED or ADJUSTMENT is a following error
  /// (a 5 N push moves W by ~12 mm; 40 mm means the arm is not where it is told).
  double following_error_limit_m = 0.04;
  /// A motorised joint's filtered speed beyond this x its limit is a fault.
  double velocity_limit_scale = 1.0;
  /// The joint velocity from the position readings must agree with the
  /// drives' own velocity (both low-pass filtered alike) within this; a
  /// longer disagreement than velocity_mismatch_ticks is a stuck or failing
  /// position signal. 0 disables (a backend without drive velocity).
  double velocity_mismatch_limit_rad_s = 0.2;
  int velocity_mismatch_ticks = 30;
  /// The brakes must report engaged within this many ticks of being asked.
  int brake_engage_timeout_ticks = 20;
  /// While the brakes are asked but not engaged (engaging, or failed), the
  /// motors hold the arm: gravity compensation and this joint damping.
  double brake_wait_damping_nm_s_rad = 0.5;

  void validate(const char* owner) const;
};

struct ControllerConfig {
  double period_s = 1e-3;  // the 1 kHz torque loop
  WristImpedanceGains impedance;
  /// FREE mode: gravity compensation only (transparent). A small optional
  /// viscous term at W, 0 by default.
  double free_damping_n_s_m = 0.0;
  /// Joint velocities: backward difference of the encoders, then a first-order low-pass.
  double velocity_filter_cutoff_hz = 50.0;
  /// Safety filter: per-joint torque rate limit (N m / s). Per-joint saturation
  /// comes from the model's torque limits, scaled by torque_limit_scale (<= 1).
  Eigen::Vector3d torque_rate_limit_nm_s = Eigen::Vector3d::Constant(300.0);
  double torque_limit_scale = 1.0;
  SetpointLimits adjustment;
  TargetingConfig targeting;
  WatchdogConfig watchdog;
  MonitorConfig monitor;
  /// Ticks kept by the flight recorder (dumped when a FAULT latches).
  int flight_recorder_ticks = 2000;

  /// Throws ConfigError naming the first invalid field.
  void validate() const;
};

}  // namespace freewrist
