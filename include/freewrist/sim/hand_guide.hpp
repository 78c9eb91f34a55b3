// The clinician's hand in the simulator: a compliant grip that pulls the
// wrist centre W along a planned path (a spring and damper between the hand
// and the probe handle), added to whatever environment holds the probe. With
// the robot in FREE mode this is comanipulation: the hand moves the probe,
// the tissue decides its orientation.
#pragma once

#include <memory>

#include <Eigen/Core>

#include "freewrist/sim/environment.hpp"

namespace freewrist {

using PathRows = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct HandGrip {
  double stiffness_n_m = 400.0;  // a relaxed grip on a light probe handle
  double damping_n_s_m = 20.0;
  /// The hand's force is bounded, as a real hand's is.
  double max_force_n = 20.0;
  /// Let go of the probe once the path is over (then the robot holds it alone).
  bool release_at_end = false;

  void validate() const;  // ConfigError naming the field
};

class HandGuidedEnvironment final : public WristEnvironment {
 public:
  /// path_W: the hand's target for W (base frame), one row every path_period_s
  /// from path_start_s; before the start and after the end the hand holds the
  /// first or last point. Throws ConfigError (empty or non-finite path,
  /// non-positive period, null inner environment, bad grip).
  HandGuidedEnvironment(std::shared_ptr<WristEnvironment> inner, const PathRows& path_W, double path_start_s,
                        double path_period_s, const HandGrip& grip = HandGrip{});

  /// The inner environment's axis and force, plus the hand's pull on W.
  EnvironmentStatus evaluate(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_previous,
                             EnvironmentSample& out) noexcept override;
  void reset() noexcept override;

  /// The hand's target at time t (interpolated, held beyond the ends).
  Eigen::Vector3d hand_target(double t_s) const noexcept;
  Eigen::Vector3d hand_target_velocity(double t_s) const noexcept;
  const Eigen::Vector3d& last_hand_force() const noexcept { return last_hand_force_; }
  double path_end_s() const noexcept;
  const std::shared_ptr<WristEnvironment>& inner() const noexcept { return inner_; }

 private:
  std::shared_ptr<WristEnvironment> inner_;
  PathRows path_;
  double start_s_;
  double period_s_;
  HandGrip grip_;
  Eigen::Vector3d last_hand_force_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d W_previous_ = Eigen::Vector3d::Zero();
  double t_previous_ = 0.0;
  bool has_previous_ = false;
};

}  // namespace freewrist
