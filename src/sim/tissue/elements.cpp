#include "freewrist/sim/tissue/elements.hpp"

#include <cmath>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

[[noreturn]] void fail(const std::string& field, const std::string& member, const std::string& reason) {
  throw ConfigError(field + "." + member + ": " + reason);
}

std::string number(double value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

void require_non_negative(double value, const std::string& field, const char* member) {
  if (!std::isfinite(value)) fail(field, member, "must be finite (got " + number(value) + ")");
  if (value < 0.0) fail(field, member, "must be >= 0 (got " + number(value) + ")");
}

void require_finite(const Eigen::Vector3d& value, const std::string& field, const char* member) {
  if (!value.allFinite()) fail(field, member, "must be finite");
}

}  // namespace

// ------------------------------------------------------------------ SpringLaw

void SpringLawConfig::validate(const std::string& field) const {
  const Eigen::Matrix3d& K = stiffness_n_m;
  if (!K.allFinite()) fail(field, "stiffness_n_m", "must be finite");
  const double scale = std::max(1.0, K.cwiseAbs().maxCoeff());
  if ((K - K.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) fail(field, "stiffness_n_m", "must be symmetric");
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(K, Eigen::EigenvaluesOnly);
  if (eig.eigenvalues().minCoeff() < -1e-9 * scale)
    fail(field, "stiffness_n_m",
         "must be positive semi-definite (smallest eigenvalue " + number(eig.eigenvalues().minCoeff()) + " N/m)");
  require_non_negative(stiffening_length_m, field, "stiffening_length_m");
  require_non_negative(barrier_radius_m, field, "barrier_radius_m");
  require_non_negative(barrier_stiffness_n_m, field, "barrier_stiffness_n_m");
  if (barrier_radius_m > 0.0 && !(barrier_stiffness_n_m > 0.0))
    fail(field, "barrier_stiffness_n_m", "must be > 0 when barrier_radius_m > 0");
  require_finite(barrier_axis, field, "barrier_axis");
  const double n = barrier_axis.norm();
  if (n != 0.0 && n < 1e-9) fail(field, "barrier_axis", "must be zero (a radial barrier) or a direction");
}

SpringLaw::SpringLaw(const SpringLawConfig& config, const std::string& field) : config_(config) {
  config_.validate(field);
  config_.stiffness_n_m = 0.5 * (config_.stiffness_n_m + config_.stiffness_n_m.transpose()).eval();
  if (config_.stiffening_length_m > 0.0) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(config_.stiffness_n_m, Eigen::EigenvaluesOnly);
    const double k_max = eig.eigenvalues().maxCoeff();
    if (k_max > 0.0) stiffening_c_ = k_max * config_.stiffening_length_m * config_.stiffening_length_m;
  }
  if (config_.barrier_axis.norm() > 0.0) {
    const Eigen::Vector3d n = config_.barrier_axis.normalized();
    config_.barrier_axis = n;
    barrier_projector_ = Eigen::Matrix3d::Identity() - n * n.transpose();
  }
}

void SpringLaw::evaluate(const Eigen::Vector3d& delta, double& energy, Eigen::Vector3d& gradient,
                         Eigen::Matrix3d& hessian) const noexcept {
  const Eigen::Matrix3d& K = config_.stiffness_n_m;
  const Eigen::Vector3d f = K * delta;
  const double q = delta.dot(f);
  if (stiffening_c_ > 0.0) {
    const double c = stiffening_c_;
    const double a = 1.0 + q / c;
    energy = 0.5 * q + q * q / (4.0 * c);
    gradient = a * f;
    hessian = a * K + (2.0 / c) * f * f.transpose();
  } else {
    energy = 0.5 * q;
    gradient = f;
    hessian = K;
  }
  const double r_b = config_.barrier_radius_m;
  if (r_b > 0.0) {
    const Eigen::Vector3d d_l = barrier_projector_ * delta;
    const double rho = d_l.norm();
    if (rho > r_b) {
      const double k_b = config_.barrier_stiffness_n_m;
      const double e = rho - r_b;
      const Eigen::Vector3d n = d_l / rho;
      energy += 0.5 * k_b * e * e;
      gradient += (k_b * e) * n;
      hessian += k_b * ((1.0 - r_b / rho) * barrier_projector_ + (r_b / rho) * (n * n.transpose()));
    }
  }
}

// ------------------------------------------------------------------ anchors

void CreepConfig::validate(const std::string& field) const {
  require_non_negative(time_constant_s, field, "time_constant_s");
  require_non_negative(fraction, field, "fraction");
  if (fraction > 1.0) fail(field, "fraction", "must be in [0, 1] (got " + number(fraction) + ")");
  if (std::isnan(max_drift_m) || !(max_drift_m > 0.0))
    fail(field, "max_drift_m", "must be > 0 (infinity: no limit) (got " + number(max_drift_m) + ")");
}

void AnchorMotionConfig::validate(const std::string& field) const {
  require_finite(amplitude_m, field, "amplitude_m");
  require_non_negative(frequency_hz, field, "frequency_hz");
  if (!std::isfinite(phase_rad)) fail(field, "phase_rad", "must be finite");
}

void AnchorConfig::validate(const std::string& field) const {
  require_finite(rest_point_m, field, "rest_point_m");
  creep.validate(field + ".creep");
  motion.validate(field + ".motion");
}

Eigen::Vector3d motion_offset(const AnchorMotionConfig& motion, double t_s) noexcept {
  if (motion.amplitude_m.isZero(0.0)) return Eigen::Vector3d::Zero();
  return motion.amplitude_m * std::sin(kTwoPi * motion.frequency_hz * t_s + motion.phase_rad);
}

Anchor::Anchor(const AnchorConfig& config) : config_(config) { reset(); }

void Anchor::reset() noexcept {
  creep_point_ = config_.rest_point_m;
  offset_.setZero();
  rest_point_ = creep_point_;
  contact_relative_ = creep_point_;
  has_contact_ = false;
  started_ = false;
  t_last_s_ = 0.0;
}

void Anchor::advance(double t_s) noexcept {
  if (!std::isfinite(t_s)) return;
  if (!started_) {
    started_ = true;
  } else {
    const double dt = t_s - t_last_s_;
    const CreepConfig& creep = config_.creep;
    if (dt > 0.0 && has_contact_ && creep.enabled()) {
      const Eigen::Vector3d& A0 = config_.rest_point_m;
      const Eigen::Vector3d target = A0 + creep.fraction * (contact_relative_ - A0);
      const double decay = std::exp(-dt / creep.time_constant_s);
      creep_point_ = target + decay * (creep_point_ - target);
      const Eigen::Vector3d drift = creep_point_ - A0;
      const double n = drift.norm();
      if (n > creep.max_drift_m) creep_point_ = A0 + (creep.max_drift_m / n) * drift;
    }
    // Time going backwards (a restarted simulation) restarts the clock.
  }
  t_last_s_ = t_s;
  offset_ = motion_offset(config_.motion, t_s);
  rest_point_ = creep_point_ + offset_;
}

void Anchor::commit(const Eigen::Vector3d& O_contact_point) noexcept {
  if (!O_contact_point.allFinite()) return;
  contact_relative_ = O_contact_point - offset_;
  has_contact_ = true;
}

// ------------------------------------------------------------------ ring

RingElement::RingElement(const RingConfig& config)
    : config_(config), law_(config.law, "ring '" + config.name + "'.law"), anchor_() {
  const std::string field = "ring '" + config_.name + "'";
  config_.anchor.validate(field + ".anchor");
  if (!std::isfinite(config_.end_fade_m) || !(config_.end_fade_m > 0.0))
    fail(field, "end_fade_m", "must be finite and > 0 (got " + number(config_.end_fade_m) + ")");
  config_.law = law_.config();
  anchor_ = Anchor(config_.anchor);
  contact_point_ = config_.anchor.rest_point_m;
}

double RingElement::contact_arc_length(const ProbePose& pose, const Eigen::Vector3d& O_rest) noexcept {
  const double s = (O_rest - pose.O_W).dot(pose.O_axis);
  return std::max(0.0, std::min(pose.length_m, s));
}

namespace {
// Quintic smoothstep S(x) (0 below 0, 1 above 1, C2) and its derivatives.
void smoothstep(double x, double& S, double& dS, double& d2S) noexcept {
  if (x <= 0.0) {
    S = dS = d2S = 0.0;
  } else if (x >= 1.0) {
    S = 1.0;
    dS = d2S = 0.0;
  } else {
    const double y = 1.0 - x;
    S = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    dS = 30.0 * x * x * y * y;
    d2S = 60.0 * x * y * (1.0 - 2.0 * x);
  }
}
}  // namespace

void RingElement::window(double s_m, double length_m, double fade_m, double& w, double& dw, double& d2w) noexcept {
  double Sa, dSa, d2Sa, Sb, dSb, d2Sb;
  smoothstep(s_m / fade_m, Sa, dSa, d2Sa);
  smoothstep((length_m - s_m) / fade_m, Sb, dSb, d2Sb);
  const double inv = 1.0 / fade_m;
  w = Sa * Sb;
  dw = inv * (dSa * Sb - Sa * dSb);
  d2w = inv * inv * (d2Sa * Sb - 2.0 * dSa * dSb + Sa * d2Sb);
}

bool RingElement::add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept {
  const Eigen::Vector3d& u = pose.O_axis;
  const Eigen::Vector3d r = anchor_.rest_point() - pose.O_W;
  const double s = r.dot(u);  // the closest point of the probe's line
  double w, dw, d2w;
  window(s, pose.length_m, config_.end_fade_m, w, dw, d2w);
  if (w == 0.0) return true;  // the ring does not touch the probe
  const Eigen::Vector3d delta = s * u - r;  // P(s) - A, orthogonal to u
  double E0;
  Eigen::Vector3d g;
  Eigen::Matrix3d H;
  law_.evaluate(delta, E0, g, H);
  if (!std::isfinite(E0)) return false;
  // delta = (r.u) u - r: d(delta)/du = u r' + s I, d(delta)/dW = I - u u';
  // ds/du = r, ds/dW = -u.
  Eigen::Matrix3d J = u * r.transpose();
  J.diagonal().array() += s;
  const Eigen::Vector3d grad_u0 = J.transpose() * g;
  terms.energy_j += w * E0;
  terms.normal_force_n += w * g.norm();
  terms.grad_axis += w * grad_u0 + (E0 * dw) * r;
  terms.hess_axis += w * (J.transpose() * H * J + r * g.transpose() + g * r.transpose());
  if (dw != 0.0 || d2w != 0.0)
    terms.hess_axis += dw * (r * grad_u0.transpose() + grad_u0 * r.transpose()) + (E0 * d2w) * (r * r.transpose());
  terms.grad_wrist += w * (g - u * u.dot(g)) - (E0 * dw) * u;
  return true;
}

void RingElement::commit(const ProbePose& pose) noexcept {
  contact_point_ = pose.point(contact_arc_length(pose, anchor_.rest_point()));
  ProbeTerms t;
  add_terms(pose, t);
  contact_force_ = -t.grad_wrist;
  anchor_.commit(contact_point_);
}

void RingElement::reset() noexcept {
  anchor_.reset();
  contact_point_ = config_.anchor.rest_point_m;
  contact_force_.setZero();
}

// ------------------------------------------------------------------ point contact

PointContactElement::PointContactElement(const PointContactConfig& config)
    : config_(config), law_(config.law, "point contact '" + config.name + "'.law"), anchor_() {
  const std::string field = "point contact '" + config_.name + "'";
  config_.anchor.validate(field + ".anchor");
  if (!config_.at_tip) require_non_negative(config_.arc_length_m, field, "arc_length_m");
  config_.law = law_.config();
  anchor_ = Anchor(config_.anchor);
  contact_point_ = config_.anchor.rest_point_m;
}

bool PointContactElement::add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept {
  const double s = arc_length(pose);
  const Eigen::Vector3d delta = pose.point(s) - anchor_.rest_point();
  double energy;
  Eigen::Vector3d g;
  Eigen::Matrix3d H;
  law_.evaluate(delta, energy, g, H);
  if (!std::isfinite(energy)) return false;
  terms.energy_j += energy;
  terms.normal_force_n += g.norm();
  terms.grad_axis += s * g;
  terms.hess_axis += (s * s) * H;
  terms.grad_wrist += g;
  return true;
}

void PointContactElement::commit(const ProbePose& pose) noexcept {
  contact_point_ = pose.point(arc_length(pose));
  double energy;
  Eigen::Vector3d g;
  Eigen::Matrix3d H;
  law_.evaluate(contact_point_ - anchor_.rest_point(), energy, g, H);
  contact_force_ = -g;
  anchor_.commit(contact_point_);
}

void PointContactElement::reset() noexcept {
  anchor_.reset();
  contact_point_ = config_.anchor.rest_point_m;
  contact_force_.setZero();
}

// ------------------------------------------------------------------ probe weight

ProbeWeightConfig ProbeWeightConfig::of(const ApolloModel& model) {
  model.validate();
  ProbeWeightConfig config;
  config.mass_kg = model.probe.mass_kg;
  config.com_distance_m = model.probe_center_of_mass_distance_m();
  config.gravity_m_s2 = model.gravity_in_base_m_s2;
  return config;
}

void ProbeWeightConfig::validate(const std::string& field) const {
  require_non_negative(mass_kg, field, "mass_kg");
  require_non_negative(com_distance_m, field, "com_distance_m");
  require_finite(gravity_m_s2, field, "gravity_m_s2");
  if (gravity_m_s2.norm() > 30.0) fail(field, "gravity_m_s2", "norm must be <= 30 m/s^2 (check the units)");
}

ProbeWeightElement::ProbeWeightElement(const ProbeWeightConfig& config) : config_(config) {
  config_.validate("probe weight '" + config_.name + "'");
  moment_arm_weight_ = config_.mass_kg * config_.com_distance_m * config_.gravity_m_s2;
}

bool ProbeWeightElement::add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept {
  // E = -m g . (W + s_c u); the -m g . W part is the arm model's (see the header).
  terms.energy_j -= moment_arm_weight_.dot(pose.O_axis);
  terms.grad_axis -= moment_arm_weight_;
  return true;
}

}  // namespace freewrist
