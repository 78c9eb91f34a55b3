// What surrounds the probe in the simulator: it decides the probe axis (the
// passive wrist follows the tissue) and the force the surroundings put on the
// robot at the wrist centre W. The tissue models know no controller.
#pragma once

#include <Eigen/Core>

namespace freewrist {

enum class EnvironmentStatus : int {
  kOk = 0,
  kNotConverged = 1,  // the equilibrium solve did not reach its tolerance
  kInvalidInput = 2,  // non-finite W or axis
};

const char* to_string(EnvironmentStatus status);

struct EnvironmentSample {
  Eigen::Vector3d O_probe_axis = Eigen::Vector3d::UnitX();  // unit, W -> T, base frame
  Eigen::Vector3d O_force_on_wrist_n = Eigen::Vector3d::Zero();  // applied to the robot at W
};

class WristEnvironment {
 public:
  virtual ~WristEnvironment() = default;
  /// The quasi-static probe axis and the force on the robot at W, for the
  /// wrist at O_W at time t. O_axis_previous warm-starts the solve.
  /// Called from the simulated 1 kHz loop: no allocation, no exception.
  virtual EnvironmentStatus evaluate(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_previous,
                                     EnvironmentSample& out) noexcept = 0;
  /// Back to the initial state (creep, breathing phase, hand path...): called
  /// by SimBackend::reset(). Stateless environments need not override it.
  virtual void reset() noexcept {}
};

/// Free space: the clinician holds the probe orientation (the paper's
/// movement 1). The axis stays constant and nothing pushes on W.
class FreeSpaceEnvironment final : public WristEnvironment {
 public:
  /// Throws ConfigError for a non-finite or zero axis.
  explicit FreeSpaceEnvironment(const Eigen::Vector3d& O_probe_axis);
  EnvironmentStatus evaluate(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_previous,
                             EnvironmentSample& out) noexcept override;
  const Eigen::Vector3d& probe_axis() const { return O_axis_; }

 private:
  Eigen::Vector3d O_axis_;
};

/// A linear spring pulling W towards a rest point (an idealised tissue
/// stiffness at W, used for the LOCKED stability checks), the axis held
/// constant as in free space.
class WristSpringEnvironment final : public WristEnvironment {
 public:
  /// stiffness: 3x3 symmetric positive semi-definite, N/m. Throws ConfigError.
  WristSpringEnvironment(const Eigen::Vector3d& O_probe_axis, const Eigen::Vector3d& O_rest_point,
                         const Eigen::Matrix3d& stiffness_n_m);
  EnvironmentStatus evaluate(double t_s, const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_axis_previous,
                             EnvironmentSample& out) noexcept override;

 private:
  Eigen::Vector3d O_axis_;
  Eigen::Vector3d O_rest_;
  Eigen::Matrix3d stiffness_;
};

}  // namespace freewrist
