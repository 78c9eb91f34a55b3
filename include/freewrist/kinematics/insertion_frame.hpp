// The insertion frame I of the paper (docs/model.md): y along the probe axis
// (penetration, from W toward T), x and z lateral. Every J, gain and
// target of the paper (e.g. J_init = diag(-0.15, 1, -0.15)) is in it, and
// the estimators expect their samples in it.
//
// It is fixed at a reference instant (typically the start of an estimation
// sequence), from the probe axis then:
//   y_I = axis / ||axis||
//   z_I = the reference "up" vector (base +z by default) made orthogonal to
//         y_I: z_I = (up - (up . y_I) y_I) / ||...||, the lateral direction
//         closest to vertical;
//   x_I = y_I x z_I (right-handed).
// Fallback: when the axis is within asin(kUpParallelSin) ~ 5.7 deg of up (or
// of -up), z_I is built the same way from the base unit axis least aligned
// with the axis instead, and used_fallback() says so.
// At the nominal pose (probe along base +x, docs/model.md): x_I = -y_O,
// y_I = x_O, z_I = z_O.
//
// R_IO maps base-frame vectors to the insertion frame: I_v = R_IO O_v. Points
// are taken relative to the frame origin (W at the reference instant):
// I_p = R_IO (O_p - O_origin). An interaction matrix transforms as
// I_J = R_IO O_J R_IO^T (it maps vectors to vectors, so no origin).
#pragma once

#include <Eigen/Core>

namespace freewrist {

class InsertionFrame {
 public:
  /// |up x axis| / (|up| |axis|) below this selects the fallback lateral reference.
  static constexpr double kUpParallelSin = 0.1;

  /// Identity: base frame = insertion frame, origin at the base origin.
  InsertionFrame() = default;

  /// From the probe axis O_axis (any length > 0) at the reference instant.
  /// Throws ConfigError for a zero or non-finite axis or up vector.
  static InsertionFrame from_probe_axis(const Eigen::Vector3d& O_axis,
                                        const Eigen::Vector3d& O_up = Eigen::Vector3d::UnitZ(),
                                        const Eigen::Vector3d& O_origin = Eigen::Vector3d::Zero());
  /// From W and T at the reference instant: axis T - W, origin W.
  static InsertionFrame from_points(const Eigen::Vector3d& O_W, const Eigen::Vector3d& O_T,
                                    const Eigen::Vector3d& O_up = Eigen::Vector3d::UnitZ());

  /// Rotation base -> insertion (rows are x_I, y_I, z_I in base coordinates).
  const Eigen::Matrix3d& R_IO() const noexcept { return R_IO_; }
  Eigen::Matrix3d R_OI() const noexcept { return R_IO_.transpose(); }
  const Eigen::Vector3d& origin() const noexcept { return O_origin_; }
  /// y_I in base coordinates.
  Eigen::Vector3d axis() const noexcept { return R_IO_.row(1).transpose(); }
  bool used_fallback() const noexcept { return used_fallback_; }

  Eigen::Vector3d vector_to_insertion(const Eigen::Vector3d& O_v) const noexcept { return R_IO_ * O_v; }
  Eigen::Vector3d vector_to_base(const Eigen::Vector3d& I_v) const noexcept { return R_IO_.transpose() * I_v; }
  Eigen::Vector3d point_to_insertion(const Eigen::Vector3d& O_p) const noexcept { return R_IO_ * (O_p - O_origin_); }
  Eigen::Vector3d point_to_base(const Eigen::Vector3d& I_p) const noexcept {
    return R_IO_.transpose() * I_p + O_origin_;
  }
  /// I_J = R_IO O_J R_IO^T.
  Eigen::Matrix3d J_to_insertion(const Eigen::Matrix3d& O_J) const noexcept {
    return R_IO_ * O_J * R_IO_.transpose();
  }
  /// O_J = R_IO^T I_J R_IO.
  Eigen::Matrix3d J_to_base(const Eigen::Matrix3d& I_J) const noexcept { return R_IO_.transpose() * I_J * R_IO_; }

 private:
  Eigen::Matrix3d R_IO_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d O_origin_ = Eigen::Vector3d::Zero();
  bool used_fallback_ = false;
};

}  // namespace freewrist
