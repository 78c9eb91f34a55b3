#include "freewrist/sim/tissue/tissue_environment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <Eigen/Geometry>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {
namespace {

[[noreturn]] void fail(const std::string& field, const std::string& reason) { throw ConfigError(field + ": " + reason); }

std::string number(double value) {
  std::ostringstream os;
  os << value;
  return os.str();
}

void require_positive(double value, const std::string& field) {
  if (!std::isfinite(value) || !(value > 0.0)) fail(field, "must be finite and > 0 (got " + number(value) + ")");
}

void require_non_negative(double value, const std::string& field) {
  if (!std::isfinite(value)) fail(field, "must be finite (got " + number(value) + ")");
  if (value < 0.0) fail(field, "must be >= 0 (got " + number(value) + ")");
}

// An orthonormal basis (e1, e2) of the plane tangent to the sphere at unit u.
void tangent_basis(const Eigen::Vector3d& u, Eigen::Vector3d& e1, Eigen::Vector3d& e2) noexcept {
  int i = 0;
  u.cwiseAbs().minCoeff(&i);
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  a(i) = 1.0;
  e1 = (a - u(i) * u).normalized();
  e2 = u.cross(e1);
}

// The exponential map of the sphere at u along the tangent vector v.
Eigen::Vector3d exp_map(const Eigen::Vector3d& u, const Eigen::Vector3d& v) noexcept {
  const double theta = v.norm();
  if (!(theta > 0.0)) return u;
  return (std::cos(theta) * u + (std::sin(theta) / theta) * v).normalized();
}

// The tangent gradient g2 and Riemannian Hessian H2 in the basis (e1, e2).
struct TangentModel {
  Eigen::Vector3d e1, e2;
  Eigen::Vector2d g;
  Eigen::Matrix2d H;
  double lambda_min = 0.0, lambda_max = 0.0;
  Eigen::Vector2d v_min = Eigen::Vector2d::UnitX();
};

void tangent_model(const Eigen::Vector3d& u, const ProbeTerms& t, TangentModel& m) noexcept {
  tangent_basis(u, m.e1, m.e2);
  m.g << m.e1.dot(t.grad_axis), m.e2.dot(t.grad_axis);
  // Riemannian Hessian on the unit sphere: P (d2E/du2 - (u . dE/du) I) P.
  const double radial = u.dot(t.grad_axis);
  const Eigen::Vector3d h1 = t.hess_axis * m.e1;
  const Eigen::Vector3d h2 = t.hess_axis * m.e2;
  const double a = m.e1.dot(h1) - radial;
  const double d = m.e2.dot(h2) - radial;
  const double b = 0.5 * (m.e1.dot(h2) + m.e2.dot(h1));
  m.H << a, b, b, d;
  const double mean = 0.5 * (a + d);
  const double radius = std::hypot(0.5 * (a - d), b);
  m.lambda_min = mean - radius;
  m.lambda_max = mean + radius;
  if (std::abs(b) > 1e-300) {
    m.v_min = Eigen::Vector2d(m.lambda_min - d, b).normalized();
  } else {
    m.v_min = a <= d ? Eigen::Vector2d::UnitX() : Eigen::Vector2d::UnitY();
  }
}

}  // namespace

// ------------------------------------------------------------------ configuration

void TissueSolverConfig::validate(const std::string& field) const {
  if (!std::isfinite(tolerance_nm) || !(tolerance_nm >= 1e-14))
    fail(field + ".tolerance_nm", "must be finite and >= 1e-14 N m (got " + number(tolerance_nm) + ")");
  if (max_iterations < 1 || max_iterations > 10000)
    fail(field + ".max_iterations", "must be in [1, 10000] (got " + std::to_string(max_iterations) + ")");
  if (!std::isfinite(max_step_rad) || !(max_step_rad > 0.0) || max_step_rad > 3.0)
    fail(field + ".max_step_rad", "must be in (0, 3] rad (got " + number(max_step_rad) + ")");
}

void ShaftFrictionConfig::validate(const std::string& field) const {
  require_non_negative(coulomb_n, field + ".coulomb_n");
  require_non_negative(normal_coefficient, field + ".normal_coefficient");
  require_positive(stick_stiffness_n_m, field + ".stick_stiffness_n_m");
}

void TrocarConfig::validate(const std::string& field) const {
  if (!fulcrum_m.allFinite()) fail(field + ".fulcrum_m", "must be finite");
  motion.validate(field + ".motion");
}

void TissueEnvironmentConfig::validate() const {
  require_positive(probe_length_m, "TissueEnvironmentConfig.probe_length_m");
  solver.validate("TissueEnvironmentConfig.solver");
  friction.validate("TissueEnvironmentConfig.friction");
}

TissueEnvironment::TissueEnvironment(const TissueEnvironmentConfig& config) : config_(config) {
  config_.validate();
  elements_.reserve(8);
}

std::shared_ptr<RingElement> TissueEnvironment::add_ring(const RingConfig& config) {
  auto element = std::make_shared<RingElement>(config);
  elements_.push_back(element);
  return element;
}

std::shared_ptr<PointContactElement> TissueEnvironment::add_point_contact(const PointContactConfig& config) {
  if (!config.at_tip && config.arc_length_m > config_.probe_length_m)
    fail("point contact '" + config.name + "'.arc_length_m",
         "must be <= the probe length " + number(config_.probe_length_m) + " m (got " + number(config.arc_length_m) +
             ")");
  auto element = std::make_shared<PointContactElement>(config);
  elements_.push_back(element);
  return element;
}

std::shared_ptr<ProbeWeightElement> TissueEnvironment::add_probe_weight(const ProbeWeightConfig& config) {
  if (config.com_distance_m > config_.probe_length_m)
    fail("probe weight '" + config.name + "'.com_distance_m",
         "must be <= the probe length " + number(config_.probe_length_m) + " m (got " + number(config.com_distance_m) +
             ")");
  auto element = std::make_shared<ProbeWeightElement>(config);
  elements_.push_back(element);
  return element;
}

void TissueEnvironment::add_element(std::shared_ptr<TissueElement> element) {
  if (!element) fail("TissueEnvironment.add_element", "the element must not be null");
  elements_.push_back(std::move(element));
}

void TissueEnvironment::set_trocar(const TrocarConfig& config) {
  config.validate("trocar '" + config.name + "'");
  trocar_ = config;
  has_trocar_ = true;
  trocar_point_ = trocar_.fulcrum_m;
}

void TissueEnvironment::set_friction(const ShaftFrictionConfig& config) {
  config.validate("TissueEnvironment.friction");
  config_.friction = config;
}

void TissueEnvironment::set_solver(const TissueSolverConfig& config) {
  config.validate("TissueEnvironment.solver");
  config_.solver = config;
}

// ------------------------------------------------------------------ the cycle

void TissueEnvironment::advance(double t_s) noexcept {
  if (!std::isfinite(t_s)) return;
  for (const auto& element : elements_) element->advance(t_s);
  if (has_trocar_) trocar_point_ = trocar_.fulcrum_m + motion_offset(trocar_.motion, t_s);
}

void TissueEnvironment::reset() noexcept {
  for (const auto& element : elements_) element->reset();
  trocar_point_ = trocar_.fulcrum_m;
  has_previous_wrist_ = false;
  O_W_previous_.setZero();
  stick_m_ = 0.0;
  O_friction_force_.setZero();
  O_held_tissue_force_.setZero();
  last_ = TissueEquilibrium();
}

bool TissueEnvironment::accumulate(const ProbePose& pose, ProbeTerms& terms, int& failed) noexcept {
  terms.set_zero();
  const int n = static_cast<int>(elements_.size());
  for (int i = 0; i < n; ++i) {
    if (!elements_[static_cast<std::size_t>(i)]->add_terms(pose, terms)) {
      failed = i;
      return false;
    }
  }
  if (!std::isfinite(terms.energy_j) || !terms.grad_axis.allFinite() || !terms.hess_axis.allFinite() ||
      !terms.grad_wrist.allFinite()) {
    failed = n;  // no single culprit: the sum is not finite
    return false;
  }
  return true;
}

bool TissueEnvironment::terms(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis, ProbeTerms& out) noexcept {
  ProbePose pose;
  pose.O_W = O_W;
  pose.O_axis = O_axis;
  pose.length_m = config_.probe_length_m;
  int failed = -1;
  return accumulate(pose, out, failed);
}

EnvironmentStatus TissueEnvironment::solve_trocar(const Eigen::Vector3d& O_W, TissueEquilibrium& out) noexcept {
  const Eigen::Vector3d v = trocar_point_ - O_W;
  const double d = v.norm();
  // The fulcrum must lie on the probe, ahead of W: otherwise the probe is out of the trocar.
  if (!(d > 1e-6) || d > config_.probe_length_m) return EnvironmentStatus::kInvalidInput;
  ProbePose pose;
  pose.O_W = O_W;
  pose.O_axis = v / d;
  pose.length_m = config_.probe_length_m;
  ProbeTerms t;
  int failed = -1;
  if (!accumulate(pose, t, failed)) {
    out.failed_element = failed;
    out.O_axis = pose.O_axis;
    return EnvironmentStatus::kNotConverged;
  }
  const Eigen::Vector3d& u = pose.O_axis;
  const Eigen::Vector3d tangent = t.grad_axis - u * u.dot(t.grad_axis);
  // The fulcrum's lateral reaction R balances the elements' moment: d R = P dE/du.
  const Eigen::Vector3d reaction = tangent / d;
  out.O_axis = u;
  out.O_force_on_wrist_n = -t.grad_wrist + reaction;
  out.energy_j = t.energy_j;
  out.tangent_gradient_nm = tangent.norm();
  out.min_curvature_nm_rad = std::numeric_limits<double>::infinity();
  out.iterations = 0;
  out.normal_force_n = t.normal_force_n + reaction.norm();
  out.O_trocar_force_on_probe_n = reaction;
  return EnvironmentStatus::kOk;
}

EnvironmentStatus TissueEnvironment::equilibrium(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_guess,
                                                 TissueEquilibrium& out) noexcept {
  out = TissueEquilibrium();
  const double guess_norm = O_axis_guess.norm();
  if (!O_W.allFinite() || !O_axis_guess.allFinite() || !(guess_norm > 1e-12)) {
    out.status = EnvironmentStatus::kInvalidInput;
    return out.status;
  }
  out.O_axis = O_axis_guess / guess_norm;
  if (has_trocar_) {
    out.status = solve_trocar(O_W, out);
    return out.status;
  }

  const TissueSolverConfig& solver = config_.solver;
  const double tol = solver.tolerance_nm;
  ProbePose pose;
  pose.O_W = O_W;
  pose.O_axis = out.O_axis;
  pose.length_m = config_.probe_length_m;
  ProbeTerms t, trial;
  int failed = -1;
  if (!accumulate(pose, t, failed)) {
    out.failed_element = failed;
    out.status = EnvironmentStatus::kNotConverged;
    return out.status;
  }

  TangentModel m;
  bool converged = false;
  int iterations = 0;
  for (;;) {
    tangent_model(pose.O_axis, t, m);
    const double gnorm = m.g.norm();
    const double curvature_floor = 1e-9 * std::max(1.0, std::abs(m.lambda_max));
    Eigen::Vector2d step;
    bool escape = false;
    if (gnorm <= tol) {
      if (m.lambda_min >= -curvature_floor) {
        converged = true;
        break;
      }
      // A stationary point that is not a minimum (e.g. balanced upside down):
      // leave it along the direction of negative curvature.
      escape = true;
      step = 0.1 * m.v_min;
    } else {
      const double shift = m.lambda_min < curvature_floor ? curvature_floor - m.lambda_min : 0.0;
      Eigen::Matrix2d H = m.H;
      H.diagonal().array() += shift;
      const double det = H(0, 0) * H(1, 1) - H(0, 1) * H(1, 0);
      step = -Eigen::Vector2d(H(1, 1) * m.g(0) - H(0, 1) * m.g(1), H(0, 0) * m.g(1) - H(1, 0) * m.g(0)) / det;
      if (!step.allFinite()) step = -m.g / std::max(curvature_floor, 1e-300);
    }
    if (iterations >= solver.max_iterations) break;
    const double step_norm = step.norm();
    if (step_norm > solver.max_step_rad) step *= solver.max_step_rad / step_norm;
    const double slope = m.g.dot(step);

    // Backtracking on E. Near convergence E changes by less than its rounding
    // error: then a step that lowers the tangent gradient is accepted too. The
    // deflections are differences of positions of size |W| + L, so E carries
    // an absolute error of about eps * (contact forces) * (|W| + L).
    const double rounding =
        64.0 * std::numeric_limits<double>::epsilon() *
        (std::abs(t.energy_j) + (t.normal_force_n + 1.0) * (O_W.norm() + config_.probe_length_m));
    double alpha = 1.0;
    bool accepted = false;
    Eigen::Vector3d u_trial;
    for (int k = 0; k < 40; ++k) {
      const Eigen::Vector3d v = alpha * (step(0) * m.e1 + step(1) * m.e2);
      u_trial = exp_map(pose.O_axis, v);
      ProbePose trial_pose = pose;
      trial_pose.O_axis = u_trial;
      if (!accumulate(trial_pose, trial, failed)) {
        out.failed_element = failed;
        break;
      }
      if (escape) {
        accepted = trial.energy_j < t.energy_j;
      } else if (trial.energy_j <= t.energy_j + 1e-4 * alpha * slope) {
        accepted = true;
      } else if (trial.energy_j <= t.energy_j + rounding) {
        const Eigen::Vector3d tg = trial.grad_axis - u_trial * u_trial.dot(trial.grad_axis);
        accepted = tg.norm() < gnorm;
      }
      if (accepted) break;
      alpha *= 0.5;
    }
    if (!accepted) break;
    ++iterations;
    pose.O_axis = u_trial;
    t = trial;
  }

  out.O_axis = pose.O_axis;
  out.O_force_on_wrist_n = -t.grad_wrist;
  out.energy_j = t.energy_j;
  out.tangent_gradient_nm = m.g.norm();
  out.min_curvature_nm_rad = m.lambda_min;
  out.iterations = iterations;
  out.normal_force_n = t.normal_force_n;
  out.status = converged ? EnvironmentStatus::kOk : EnvironmentStatus::kNotConverged;
  return out.status;
}

EnvironmentStatus TissueEnvironment::evaluate(double t_s, const Eigen::Vector3d& O_W,
                                              const Eigen::Vector3d& O_axis_previous,
                                              EnvironmentSample& out) noexcept {
  if (!std::isfinite(t_s) || !O_W.allFinite() || !O_axis_previous.allFinite() ||
      !(O_axis_previous.norm() > 1e-12))
    return EnvironmentStatus::kInvalidInput;
  advance(t_s);
  const EnvironmentStatus status = equilibrium(O_W, O_axis_previous, last_);
  if (status == EnvironmentStatus::kInvalidInput) return status;
  if (last_.failed_element >= 0) {
    // An element could not be evaluated: hold the previous axis and the last good force.
    out.O_probe_axis = O_axis_previous.normalized();
    out.O_force_on_wrist_n = O_held_tissue_force_ + O_friction_force_;
    return status;
  }
  ProbePose pose;
  pose.O_W = O_W;
  pose.O_axis = last_.O_axis;
  pose.length_m = config_.probe_length_m;
  for (const auto& element : elements_) element->commit(pose);

  const ShaftFrictionConfig& friction = config_.friction;
  if (friction.enabled()) {
    if (has_previous_wrist_) stick_m_ += last_.O_axis.dot(O_W - O_W_previous_);
    const double limit =
        (friction.coulomb_n + friction.normal_coefficient * last_.normal_force_n) / friction.stick_stiffness_n_m;
    stick_m_ = std::max(-limit, std::min(limit, stick_m_));
    O_friction_force_ = (-friction.stick_stiffness_n_m * stick_m_) * last_.O_axis;
  } else {
    stick_m_ = 0.0;
    O_friction_force_.setZero();
  }
  O_W_previous_ = O_W;
  has_previous_wrist_ = true;
  O_held_tissue_force_ = last_.O_force_on_wrist_n;

  out.O_probe_axis = last_.O_axis;
  out.O_force_on_wrist_n = last_.O_force_on_wrist_n + O_friction_force_;
  return status;
}

// ------------------------------------------------------------------ J by finite differences

Eigen::Matrix3d interaction_matrix_fd(WristEnvironment& environment, double t_s, const Eigen::Vector3d& O_W,
                                      const Eigen::Vector3d& O_axis, double probe_length_m, double step_m,
                                      EnvironmentStatus* worst) noexcept {
  if (!std::isfinite(step_m) || !(step_m > 0.0) || !std::isfinite(probe_length_m) || !O_W.allFinite() ||
      !O_axis.allFinite()) {
    if (worst) *worst = EnvironmentStatus::kInvalidInput;
    return Eigen::Matrix3d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  auto* tissue = dynamic_cast<TissueEnvironment*>(&environment);
  EnvironmentStatus worst_status = EnvironmentStatus::kOk;
  const auto tip = [&](const Eigen::Vector3d& W) {
    Eigen::Vector3d axis;
    EnvironmentStatus status;
    if (tissue) {
      TissueEquilibrium eq;
      status = tissue->equilibrium(W, O_axis, eq);
      axis = eq.O_axis;
    } else {
      EnvironmentSample sample;
      sample.O_probe_axis = O_axis;
      status = environment.evaluate(t_s, W, O_axis, sample);
      axis = sample.O_probe_axis;
    }
    if (static_cast<int>(status) > static_cast<int>(worst_status)) worst_status = status;
    return Eigen::Vector3d(W + probe_length_m * axis);
  };
  Eigen::Matrix3d J;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d h = step_m * Eigen::Vector3d::Unit(i);
    J.col(i) = (tip(O_W + h) - tip(O_W - h)) / (2.0 * step_m);
  }
  // A difference that overflowed is no derivative: say so rather than return it as OK.
  if (!J.allFinite()) worst_status = EnvironmentStatus::kInvalidInput;
  if (worst) *worst = worst_status;
  return J;
}

}  // namespace freewrist
