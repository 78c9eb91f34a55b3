// The built-in tissue elements of the orifice simulator (docs/tissue.md).
//
// - RingElement: an elastic orifice or canal-wall ring. Rest point A, stiffness
//   K (3x3), acting on the shaft point closest to A (the shaft slides through
//   the ring without friction: the contact point follows the probe). When the
//   closest point nears an end of the probe (the tip withdrawn through the
//   ring) the contact fades out smoothly over end_fade_m, so that the energy
//   stays twice differentiable (a clamped contact point has a kink in its
//   gradient for an anisotropic K, which stalls Newton).
// - PointContactElement: a spring between a fixed point of the probe (by
//   default the tip T, e.g. the cervix) and a rest point C, with an optional
//   stiff barrier beyond a radius (the tip's anatomical mobility).
// - ProbeWeightElement: the moment of the probe's weight about W.
//
// Every spring follows a SpringLaw of the deflection delta = (contact point -
// rest point): linear, optionally stiffening with deflection (foam), optionally
// with a barrier. Every rest point is an Anchor: it may creep (relax towards
// the current contact point with a time constant) and move with a slow
// physiological motion (breathing). Configuration structs validate with
// ConfigError naming the field; the elements allocate nothing once built.
#pragma once

#include <limits>
#include <string>

#include <Eigen/Core>

#include "freewrist/model/apollo_model.hpp"
#include "freewrist/sim/tissue/element.hpp"

namespace freewrist {

/// E(delta) = 1/2 q + q^2 / (4 c) + barrier, q = delta' K delta,
/// c = lambda_max(K) * stiffening_length^2 (no stiffening term when 0): the
/// secant stiffness is K (1 + q / c), i.e. it doubles along the stiffest
/// principal direction at a deflection of stiffening_length.
/// Barrier: E_b = 1/2 k_b (rho - r_b)^2 for rho > r_b, rho = |(I - n n') delta|
/// (n = barrier_axis, unit; zero: rho = |delta|).
struct SpringLawConfig {
  Eigen::Matrix3d stiffness_n_m = Eigen::Matrix3d::Zero();  // symmetric PSD
  double stiffening_length_m = 0.0;    // 0: linear
  double barrier_radius_m = 0.0;       // 0: no barrier
  double barrier_stiffness_n_m = 0.0;  // k_b, used when barrier_radius_m > 0
  Eigen::Vector3d barrier_axis = Eigen::Vector3d::Zero();  // deflection along it is not limited

  /// Throws ConfigError "<field>.<member>: reason".
  void validate(const std::string& field) const;
};

/// Evaluates a validated SpringLawConfig (derived constants precomputed).
class SpringLaw {
 public:
  SpringLaw() = default;
  /// Validates (ConfigError naming `field`).
  SpringLaw(const SpringLawConfig& config, const std::string& field);
  const SpringLawConfig& config() const { return config_; }

  /// Energy, gradient dE/ddelta and Hessian d2E/ddelta2 at delta.
  void evaluate(const Eigen::Vector3d& delta, double& energy, Eigen::Vector3d& gradient,
                Eigen::Matrix3d& hessian) const noexcept;

 private:
  SpringLawConfig config_;
  double stiffening_c_ = 0.0;  // 0: none
  Eigen::Matrix3d barrier_projector_ = Eigen::Matrix3d::Identity();
};

/// Creep (a standard-linear-solid relaxation of the rest point): the creeping
/// rest point A_c relaxes towards A_0 + fraction (P - A_0) with the time
/// constant, P the last contact point, so the long-term stiffness is
/// (1 - fraction) K; |A_c - A_0| is held within max_drift_m.
struct CreepConfig {
  double time_constant_s = 0.0;  // 0: no creep
  double fraction = 0.0;         // in [0, 1]
  double max_drift_m = std::numeric_limits<double>::infinity();

  bool enabled() const { return time_constant_s > 0.0 && fraction > 0.0; }
  void validate(const std::string& field) const;
};

/// Slow physiological motion of a rest point: amplitude sin(2 pi f t + phase).
struct AnchorMotionConfig {
  Eigen::Vector3d amplitude_m = Eigen::Vector3d::Zero();  // base frame
  double frequency_hz = 0.0;
  double phase_rad = 0.0;

  void validate(const std::string& field) const;
};

/// The motion's offset at time t_s (zero when the amplitude is zero).
Eigen::Vector3d motion_offset(const AnchorMotionConfig& motion, double t_s) noexcept;

struct AnchorConfig {
  Eigen::Vector3d rest_point_m = Eigen::Vector3d::Zero();  // base frame, at t with no motion
  CreepConfig creep;
  AnchorMotionConfig motion;

  void validate(const std::string& field) const;
};

/// The state of one rest point (creep + motion).
class Anchor {
 public:
  Anchor() = default;
  explicit Anchor(const AnchorConfig& config);
  const AnchorConfig& config() const { return config_; }

  /// The rest point now (creep state + motion at the last advance time).
  const Eigen::Vector3d& rest_point() const { return rest_point_; }
  /// The creeping part alone (no physiological motion).
  const Eigen::Vector3d& creep_point() const { return creep_point_; }

  void advance(double t_s) noexcept;
  void commit(const Eigen::Vector3d& O_contact_point) noexcept;
  void reset() noexcept;

 private:
  AnchorConfig config_;
  Eigen::Vector3d creep_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d offset_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d rest_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_relative_ = Eigen::Vector3d::Zero();  // contact - motion offset
  bool has_contact_ = false;
  bool started_ = false;
  double t_last_s_ = 0.0;
};

struct RingConfig {
  std::string name = "ring";
  AnchorConfig anchor;
  SpringLawConfig law;
  /// The contact fades out (quintic smoothstep) when the closest shaft point
  /// is within this distance of W or of the tip: E = w(s) E_law(delta),
  /// w = S(s / l) S((L - s) / l). Must be > 0.
  double end_fade_m = 0.005;
};

class RingElement final : public TissueElement {
 public:
  explicit RingElement(const RingConfig& config);
  bool add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept override;
  void advance(double t_s) noexcept override { anchor_.advance(t_s); }
  void commit(const ProbePose& pose) noexcept override;
  void reset() noexcept override;
  const char* name() const noexcept override { return config_.name.c_str(); }

  const RingConfig& config() const { return config_; }
  const Anchor& anchor() const { return anchor_; }
  /// Arc length of the shaft point closest to the rest point, clamped to [0, L].
  static double contact_arc_length(const ProbePose& pose, const Eigen::Vector3d& O_rest) noexcept;
  /// The contact window w(s) and its first two derivatives (fade length l).
  static void window(double s_m, double length_m, double fade_m, double& w, double& dw, double& d2w) noexcept;
  /// The last committed contact point, and the force it put on the probe
  /// (-dE/dW of this element).
  const Eigen::Vector3d& contact_point() const { return contact_point_; }
  const Eigen::Vector3d& contact_force_on_probe() const { return contact_force_; }

 private:
  RingConfig config_;
  SpringLaw law_;
  Anchor anchor_;
  Eigen::Vector3d contact_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_force_ = Eigen::Vector3d::Zero();
};

struct PointContactConfig {
  std::string name = "tip_contact";
  AnchorConfig anchor;
  SpringLawConfig law;
  bool at_tip = true;         // the probe point is T (arc length = L)
  double arc_length_m = 0.0;  // used when !at_tip, in [0, L]
};

class PointContactElement final : public TissueElement {
 public:
  explicit PointContactElement(const PointContactConfig& config);
  bool add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept override;
  void advance(double t_s) noexcept override { anchor_.advance(t_s); }
  void commit(const ProbePose& pose) noexcept override;
  void reset() noexcept override;
  const char* name() const noexcept override { return config_.name.c_str(); }

  const PointContactConfig& config() const { return config_; }
  const Anchor& anchor() const { return anchor_; }
  const Eigen::Vector3d& contact_point() const { return contact_point_; }
  const Eigen::Vector3d& contact_force_on_probe() const { return contact_force_; }

 private:
  double arc_length(const ProbePose& pose) const noexcept {
    return config_.at_tip ? pose.length_m : config_.arc_length_m;
  }
  PointContactConfig config_;
  SpringLaw law_;
  Anchor anchor_;
  Eigen::Vector3d contact_point_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d contact_force_ = Eigen::Vector3d::Zero();
};

/// The probe's weight about W: E = -m g . (s_c u). The constant weight force
/// at W is NOT part of this element's dE/dW: the arm's dynamics carry the
/// passive wrist and the probe as a point mass at W
/// (ApolloModel::passive_mass_kg); only the moment about W (which the passive
/// wrist cannot pass to the arm) enters the tissue equilibrium. Build it from
/// the robot's model with of(), so the probe has one set of mass properties.
struct ProbeWeightConfig {
  std::string name = "probe_weight";
  double mass_kg = 0.0;
  double com_distance_m = 0.0;  // from W along the probe
  Eigen::Vector3d gravity_m_s2 = Eigen::Vector3d(0.0, 0.0, -9.81);  // base frame

  /// The weight of model.probe (mass, centre of mass along the probe) under model's gravity.
  static ProbeWeightConfig of(const ApolloModel& model);
  void validate(const std::string& field) const;
};

class ProbeWeightElement final : public TissueElement {
 public:
  explicit ProbeWeightElement(const ProbeWeightConfig& config);
  bool add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept override;
  const char* name() const noexcept override { return config_.name.c_str(); }
  const ProbeWeightConfig& config() const { return config_; }

 private:
  ProbeWeightConfig config_;
  Eigen::Vector3d moment_arm_weight_ = Eigen::Vector3d::Zero();  // m s_c g
};

}  // namespace freewrist
