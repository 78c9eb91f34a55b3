// One tissue element of the orifice simulator (docs/tissue.md): a term of the
// energy E(u; W, t) whose minimum over the unit probe axis u gives the
// quasi-static probe orientation for a wrist centre W.
//
// The probe is the rigid segment P(s) = W + s u, s in [0, L]. An element adds
// its energy and its derivatives with respect to u (treated as a free 3-vector:
// the solver projects them on the sphere) and to W (at fixed u: the envelope
// theorem gives the force on the robot, f_W = -dE/dW at the minimum).
//
// Elements hold state that evolves with time (creep, physiological motion):
// advance(t) moves it to time t, commit(pose) tells it the equilibrium the
// environment settled on at that time. Both run on the 1 kHz path: no
// allocation, no exception. add_terms() is pure with respect to the state.
#pragma once

#include <Eigen/Core>

namespace freewrist {

/// The probe's pose: wrist centre, unit axis (W -> T), length L. Base frame.
struct ProbePose {
  Eigen::Vector3d O_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d O_axis = Eigen::Vector3d::UnitX();
  double length_m = 0.25;

  Eigen::Vector3d point(double s_m) const { return O_W + s_m * O_axis; }
  Eigen::Vector3d tip() const { return O_W + length_m * O_axis; }
};

/// Energy and derivatives accumulated over the elements. Units: J, J (per unit
/// of u), J, N (= J/m).
struct ProbeTerms {
  double energy_j = 0.0;
  Eigen::Vector3d grad_axis = Eigen::Vector3d::Zero();   // dE/du
  Eigen::Matrix3d hess_axis = Eigen::Matrix3d::Zero();   // d2E/du2 (symmetric)
  Eigen::Vector3d grad_wrist = Eigen::Vector3d::Zero();  // dE/dW at fixed u
  /// Sum of the magnitudes of the contact forces (N), for friction laws that
  /// scale with the normal force.
  double normal_force_n = 0.0;

  void set_zero() noexcept {
    energy_j = 0.0;
    grad_axis.setZero();
    hess_axis.setZero();
    grad_wrist.setZero();
    normal_force_n = 0.0;
  }
};

class TissueElement {
 public:
  TissueElement() = default;
  TissueElement(const TissueElement&) = default;
  TissueElement& operator=(const TissueElement&) = default;
  virtual ~TissueElement() = default;

  /// Adds this element's energy and derivatives at `pose` to `terms`.
  /// Returns false if it cannot (the environment then reports kNotConverged).
  virtual bool add_terms(const ProbePose& pose, ProbeTerms& terms) noexcept = 0;
  /// Moves the element's state (creep, physiological motion) to time t_s.
  virtual void advance(double /*t_s*/) noexcept {}
  /// The equilibrium the environment settled on at the last advance() time.
  virtual void commit(const ProbePose& /*pose*/) noexcept {}
  /// Back to the configured state (rest points, clocks).
  virtual void reset() noexcept {}
  /// A short name for messages and diagnostics (static storage or owned).
  virtual const char* name() const noexcept { return "element"; }
};

}  // namespace freewrist
