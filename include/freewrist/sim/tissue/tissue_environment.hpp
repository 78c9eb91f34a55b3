// The orifice simulator behind the WristEnvironment interface (docs/tissue.md).
//
// TissueEnvironment holds tissue elements (rings, point contacts, the probe
// weight, elements written in Python), an optional rigid trocar and an
// optional Coulomb friction along the shaft. For a wrist centre W it finds the
// quasi-static probe axis
//
//     u* = argmin_{|u| = 1} E(u; W, t) = sum of the elements' energies
//
// by warm-started Newton on the unit sphere (Riemannian gradient and Hessian
// in a tangent basis, a positive-definite shift where the curvature is not,
// backtracking line search on E, exponential-map retraction). Convergence is
// |(I - u u') dE/du| <= tolerance_nm: that is the magnitude of the moment of
// the tissue forces about W, which the passive wrist cannot carry. A saddle
// or maximum with zero gradient is left along its negative curvature. If the
// tolerance is not reached in max_iterations the status is kNotConverged
// (the best iterate is returned with it, never silently).
//
// The force on the robot at W is f_W = -dE/dW at u* (envelope theorem), plus
// the friction force. With a trocar the axis is fixed by the fulcrum F,
// u = (F - W)/|F - W| (the exact lever arm), and f_W = -dE/dW + (I - u u')
// dE/du / |F - W| (the total derivative of E along the constraint); with no
// other element the trocar's lateral force is zero and f_W is the axial
// friction alone.
//
// Friction along the shaft (optional) is an elasto-plastic Coulomb law: a
// stick spring of stiffness k_s along the axis whose force saturates at
// F_c = coulomb_n + normal_coefficient * (sum of contact normal forces), driven
// by the axial displacement of the shaft u . (W_k - W_{k-1}). It is axial, so
// it has no moment about W and does not change u*.
//
// Model / Data: elements are added at configuration time (allocation allowed,
// ConfigError on bad values); evaluate(), advance(), equilibrium() allocate
// nothing and throw nothing.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/tissue/element.hpp"
#include "freewrist/sim/tissue/elements.hpp"

namespace freewrist {

struct TissueSolverConfig {
  /// On the tangent gradient |(I - u u') dE/du| = the moment about W, N m.
  double tolerance_nm = 1e-10;
  int max_iterations = 50;
  /// Largest rotation of one Newton step, rad (a crude trust region).
  double max_step_rad = 0.3;

  void validate(const std::string& field) const;
};

struct ShaftFrictionConfig {
  double coulomb_n = 0.0;           // constant part of the Coulomb force, N
  double normal_coefficient = 0.0;  // mu: times the sum of contact normal forces
  double stick_stiffness_n_m = 1e4;  // pre-sliding stiffness: F_c / k_s of axial stick

  bool enabled() const { return coulomb_n > 0.0 || normal_coefficient > 0.0; }
  void validate(const std::string& field) const;
};

struct TrocarConfig {
  std::string name = "trocar";
  Eigen::Vector3d fulcrum_m = Eigen::Vector3d::Zero();  // base frame
  AnchorMotionConfig motion;                            // e.g. the abdominal wall breathing

  void validate(const std::string& field) const;
};

struct TissueEnvironmentConfig {
  double probe_length_m = 0.25;  // L: ApolloModel::probe_length_m() of the plant
  TissueSolverConfig solver;
  ShaftFrictionConfig friction;

  void validate() const;
};

/// The outcome of one equilibrium solve.
struct TissueEquilibrium {
  EnvironmentStatus status = EnvironmentStatus::kOk;
  Eigen::Vector3d O_axis = Eigen::Vector3d::UnitX();
  /// -dE/dW at u* (with a trocar: along the constraint); no friction.
  Eigen::Vector3d O_force_on_wrist_n = Eigen::Vector3d::Zero();
  double energy_j = 0.0;
  /// |(I - u u') dE/du| at u* (with a trocar: of the elements alone, the
  /// fulcrum's reaction balances it).
  double tangent_gradient_nm = 0.0;
  /// Smallest eigenvalue of the Riemannian Hessian at u*, N m / rad.
  double min_curvature_nm_rad = 0.0;
  int iterations = 0;
  double normal_force_n = 0.0;
  /// Lateral force of the trocar on the probe (zero without a trocar).
  Eigen::Vector3d O_trocar_force_on_probe_n = Eigen::Vector3d::Zero();
  /// Index of the element whose add_terms() failed, -1 if none.
  int failed_element = -1;
};

class TissueEnvironment final : public WristEnvironment {
 public:
  /// Throws ConfigError naming the field.
  explicit TissueEnvironment(const TissueEnvironmentConfig& config = TissueEnvironmentConfig());

  const TissueEnvironmentConfig& config() const { return config_; }
  double probe_length_m() const { return config_.probe_length_m; }

  // ---- configuration time (allocates; ConfigError) ----
  std::shared_ptr<RingElement> add_ring(const RingConfig& config);
  std::shared_ptr<PointContactElement> add_point_contact(const PointContactConfig& config);
  std::shared_ptr<ProbeWeightElement> add_probe_weight(const ProbeWeightConfig& config);
  /// Any element (e.g. one written in Python). Not null.
  void add_element(std::shared_ptr<TissueElement> element);
  void set_trocar(const TrocarConfig& config);
  void set_friction(const ShaftFrictionConfig& config);
  void set_solver(const TissueSolverConfig& config);

  std::size_t element_count() const { return elements_.size(); }
  const std::shared_ptr<TissueElement>& element(std::size_t i) const { return elements_.at(i); }
  bool has_trocar() const { return has_trocar_; }
  const TrocarConfig& trocar() const { return trocar_; }
  /// The fulcrum now (with its motion at the last advance time).
  const Eigen::Vector3d& trocar_point() const { return trocar_point_; }

  // ---- the cycle (no allocation, no exception) ----
  /// advance(t), equilibrium from O_axis_previous, commit, friction.
  EnvironmentStatus evaluate(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_previous,
                             EnvironmentSample& out) noexcept override;
  /// Moves every stateful part to time t_s (creep, physiological motion).
  void advance(double t_s) noexcept;
  /// The equilibrium at the current state for a wrist at O_W, warm-started at
  /// O_axis_guess. Changes no state: use it for finite differences.
  EnvironmentStatus equilibrium(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_guess,
                                TissueEquilibrium& out) noexcept;
  /// Sum of the element terms at a pose (current state). False if one fails.
  bool terms(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis, ProbeTerms& out) noexcept;
  /// Back to the configured state (rest points, clocks, friction).
  void reset() noexcept override;

  /// The last evaluate()'s equilibrium and friction force on the robot.
  const TissueEquilibrium& last_equilibrium() const { return last_; }
  const Eigen::Vector3d& friction_force() const { return O_friction_force_; }

 private:
  bool accumulate(const ProbePose& pose, ProbeTerms& terms, int& failed) noexcept;
  EnvironmentStatus solve_trocar(const Eigen::Vector3d& O_W, TissueEquilibrium& out) noexcept;

  TissueEnvironmentConfig config_;
  std::vector<std::shared_ptr<TissueElement>> elements_;
  bool has_trocar_ = false;
  TrocarConfig trocar_;
  Eigen::Vector3d trocar_point_ = Eigen::Vector3d::Zero();
  // friction state
  bool has_previous_wrist_ = false;
  Eigen::Vector3d O_W_previous_ = Eigen::Vector3d::Zero();
  double stick_m_ = 0.0;
  Eigen::Vector3d O_friction_force_ = Eigen::Vector3d::Zero();
  // The tissue force of the last evaluate() whose elements all evaluated:
  // what a failing element's ticks hold (last_ is overwritten by each solve).
  Eigen::Vector3d O_held_tissue_force_ = Eigen::Vector3d::Zero();
  TissueEquilibrium last_;
};

/// J = dT/dW by central finite differences of the equilibrium tip
/// T(W) = W + L u*(W) (base frame), at time t_s, step h. For a
/// TissueEnvironment it uses equilibrium() (no state change); for another
/// environment, evaluate(t_s, ...). `worst` (optional) receives the worst status.
Eigen::Matrix3d interaction_matrix_fd(WristEnvironment& environment, double t_s, const Eigen::Vector3d& O_W,
                                      const Eigen::Vector3d& O_axis, double probe_length_m, double step_m = 1e-5,
                                      EnvironmentStatus* worst = nullptr) noexcept;

}  // namespace freewrist
