// Tip targeting (docs/control.md, the paper's Eq. 4 and Eq. 18): moving the
// probe tip T to a biopsy target with an estimate of the interaction matrix
// J (v_T = J v_W) while the orifice deforms.
//
//   open loop (Eq. 4):   W_goal = W_0 + J^-1 (T_d - T_0), re-evaluated each
//                        time J updates; W follows a smooth set-point to it.
//   closed loop (Eq. 18): f_W = k_p J^-1 e_T + k_i int(J^-1 e_T) - k_d v_W,
//                        e_T = T_d(t) - T, T_d(t) a smooth tip set-point;
//                        tau = tau_grav + J_W^T f_W.
//
// J comes from a JacobianEstimator in the insertion frame; it is mapped to the
// base frame with the supervisor's InsertionFrame. J^-1 is the estimator's
// safe (clamped) inverse. All vectors here are in the base frame (O_).
#pragma once

#include <Eigen/Core>

#include "freewrist/control/controller_config.hpp"
#include "freewrist/angles.hpp"
#include "freewrist/control/laws.hpp"
#include "freewrist/control/modes.hpp"
#include "freewrist/control/named_enum.hpp"

namespace freewrist {

enum class TipLaw : int {
  kOpenLoop = 0,    // Eq. 4
  kClosedLoop = 1,  // Eq. 18
};

inline constexpr NamedValue<TipLaw> kTipLawNames[] = {
    {TipLaw::kOpenLoop, "open_loop", "Eq. 4: W_goal = W_0 + J^-1 (T_d - T_0)"},
    {TipLaw::kClosedLoop, "closed_loop", "Eq. 18: the impedance law on J^-1 (T_d - T)"},
};

enum class MoveOutcome : int {
  kNone = 0,
  kActive = 1,
  kArrived = 2,
  kTimeout = 3,
  kFault = 4,
  kIllConditioned = 5,
  kAborted = 6,
  kWristTravelLimit = 7,
  kRefused = 8,
};

inline constexpr NamedValue<MoveOutcome> kMoveOutcomeNames[] = {
    {MoveOutcome::kNone, "none", "no move yet"},
    {MoveOutcome::kActive, "active", "under way"},
    {MoveOutcome::kArrived, "arrived", "within tolerance for the dwell time"},
    {MoveOutcome::kTimeout, "timeout", "not arrived in time"},
    {MoveOutcome::kFault, "fault", "the supervisor faulted during the move"},
    {MoveOutcome::kIllConditioned, "ill_conditioned", "J became too ill-conditioned to invert safely: stopped"},
    {MoveOutcome::kAborted, "aborted", "another mode was requested"},
    {MoveOutcome::kWristTravelLimit, "wrist_travel_limit",
     "W reached max_wrist_travel_m from where the move started (or the open loop's goal left it or max_wrist_step_m): stopped"},
    {MoveOutcome::kRefused, "refused",
     "after the identification motion J was still too ill-conditioned or the W step too large (MoveResult.refusal)"},
};

/// Where a tip target is fixed.
enum class TargetFrame : int {
  kBase = 0,    // fixed in the base frame
  kTissue = 1,  // attached to the tissue: moves with the estimated breathing
};

inline constexpr NamedValue<TargetFrame> kTargetFrameNames[] = {
    {TargetFrame::kBase, "base", "fixed in the base frame: the tip holds it despite the tissue's motion"},
    {TargetFrame::kTissue, "tissue",
     "attached to the tissue: moves with the breathing the estimator sees (fixed if it models none)"},
};

enum class WorkspaceCheck : int {
  kInside = 0,
  kNonFinite = 1,
  kOutsideCone = 2,
  kOutsideDepth = 3,
  kOutsideTipMobility = 4,
};

inline constexpr NamedValue<WorkspaceCheck> kWorkspaceCheckNames[] = {
    {WorkspaceCheck::kInside, "inside", "inside the workspace"},
    {WorkspaceCheck::kNonFinite, "non_finite", "a NaN or Inf target"},
    {WorkspaceCheck::kOutsideCone, "outside_cone", "the probe would leave the cone of allowed orientations"},
    {WorkspaceCheck::kOutsideDepth, "outside_depth", "beyond the truncation of the cone (or behind its apex)"},
    {WorkspaceCheck::kOutsideTipMobility, "outside_tip_mobility",
     "beyond the tip's anatomical mobility (the cervix)"},
};

static_assert(lists_every_value_in_order(kTipLawNames), "kTipLawNames must list every TipLaw in order");
static_assert(lists_every_value_in_order(kMoveOutcomeNames), "kMoveOutcomeNames must list every MoveOutcome");
static_assert(lists_every_value_in_order(kWorkspaceCheckNames), "kWorkspaceCheckNames must list every WorkspaceCheck");
static_assert(lists_every_value_in_order(kTargetFrameNames), "kTargetFrameNames must list every TargetFrame");

constexpr const char* to_string(TipLaw law) noexcept { return name_in(kTipLawNames, law); }
constexpr const char* to_string(MoveOutcome outcome) noexcept { return name_in(kMoveOutcomeNames, outcome); }
constexpr const char* to_string(WorkspaceCheck check) noexcept { return name_in(kWorkspaceCheckNames, check); }
constexpr const char* to_string(TargetFrame frame) noexcept { return name_in(kTargetFrameNames, frame); }

/// Where a tip target may be (the paper, Sec. 2): a truncated cone of 40 deg
/// top angle with its apex at the insertion point, and a small mobility of the
/// tip around its rest position (1 cm radius at the cervix).
struct TargetingWorkspace {
  Eigen::Vector3d O_apex = Eigen::Vector3d::Zero();     // the insertion point
  Eigen::Vector3d O_axis = Eigen::Vector3d::UnitX();    // cone axis, into the patient (unit)
  double half_angle_rad = degrees_to_radians(20.0);
  double min_depth_m = 0.0;   // along the axis from the apex
  double max_depth_m = 0.20;
  Eigen::Vector3d O_tip_rest = Eigen::Vector3d::Zero();
  double tip_mobility_radius_m = 0.01;  // <= 0: not limited (a bench phantom)

  /// The cone around the current probe (apex wrist_to_apex_m from W along it),
  /// the tip's rest position at T.
  static TargetingWorkspace around_probe(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                         double wrist_to_apex_m, double tip_mobility_radius_m);
  void validate() const;  // ConfigError naming the field
  WorkspaceCheck check(const Eigen::Vector3d& O_T_target) const noexcept;
};

struct TipMoveRequest {
  Eigen::Vector3d O_T_target = Eigen::Vector3d::Zero();
  TipLaw law = TipLaw::kOpenLoop;
  /// Arrival: closed loop |T - T_target| <= tolerance; open loop (which cannot
  /// see the tip error) |W - W_goal| <= tolerance with its set-point arrived.
  double tolerance_m = 0.1e-3;
  /// From the start of the move proper (after an identification motion).
  double timeout_s = 20.0;
  /// Closed loop: a base-frame target, or one attached to the tissue (the
  /// open loop, blind to T, treats both as base-frame targets).
  TargetFrame target_frame = TargetFrame::kBase;
};

struct MoveResult {
  MoveOutcome outcome = MoveOutcome::kNone;
  TipLaw law = TipLaw::kOpenLoop;
  double t_start_s = 0.0;
  double t_end_s = 0.0;
  Eigen::Vector3d O_T_start = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_T_target = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_T_end = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_W_start = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_W_goal = Eigen::Vector3d::Zero();  // open loop: the last goal of W
  TargetFrame target_frame = TargetFrame::kBase;
  /// Where the target was at the end (moved with the tissue for kTissue).
  Eigen::Vector3d O_T_target_end = Eigen::Vector3d::Zero();
  /// |T_end - O_T_target_end| (the full 3-D error).
  double tip_error_m = 0.0;
  /// From the start to the instant |T - T_target| entered 0.5 mm for good; NaN if it never did.
  double time_to_half_mm_s = 0.0;
  int estimator_updates = 0;  // J updates applied during the move (identification included)
  /// An identification motion ran before the move (J refused it at first).
  bool identified = false;
  double t_request_s = 0.0;       // when the move was asked (t_start_s once the identification is over)
  double identification_s = 0.0;  // how long the identification motion took
  /// kRefused: why J still refused the move after the identification.
  CommandStatus refusal = CommandStatus::kAccepted;
  /// The largest |W - O_W_start| during the move.
  double wrist_travel_max_m = 0.0;
};

/// The rigid probe turned by J: with W_0, T_0 where a move starts, L = |T_0 - W_0|
/// and u_0 = (T_0 - W_0) / L,
///
///   T(dW) = W_0 + dW + L normalise(u_0 + G dW),   G = (I - u_0 u_0^T)(J - I) / L.
///
/// Its Jacobian at dW = 0 is J with the axial row u_0^T J replaced by u_0^T
/// (a rigid probe's tip moves along itself only as W does); beyond first
/// order it keeps |T - W| = L, so the depth a pivoting probe loses,
/// L (1 - cos theta), is in the model. solve() inverts it exactly (Newton,
/// from the linear J^-1 step). Base frame. Every call allocates nothing and throws nothing.
struct RigidProbeModel {
  Eigen::Vector3d O_W0 = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_u0 = Eigen::Vector3d::UnitX();
  double length_m = 1.0;
  Eigen::Matrix3d G = Eigen::Matrix3d::Zero();

  /// false for a non-finite input or W_0 = T_0 (the model then is left unchanged).
  bool set(const Eigen::Vector3d& O_W0, const Eigen::Vector3d& O_T0, const Eigen::Matrix3d& O_J) noexcept;
  Eigen::Vector3d tip(const Eigen::Vector3d& O_dW) const noexcept;
  /// dT/d(dW) at dW (analytic).
  Eigen::Matrix3d jacobian(const Eigen::Vector3d& O_dW) const noexcept;
  /// dW with tip(dW) = O_T_target within tolerance_m, Newton from O_dW_initial;
  /// false (O_dW_out untouched) if it does not converge in max_iterations,
  /// meets a singular Jacobian or a non-finite value.
  bool solve(const Eigen::Vector3d& O_T_target, const Eigen::Vector3d& O_dW_initial, Eigen::Vector3d& O_dW_out,
             double tolerance_m = 1e-9, int max_iterations = 30) const noexcept;
};

}  // namespace freewrist
