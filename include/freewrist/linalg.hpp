// Small fixed-size linear algebra shared by every area (Eigen only, header
// only, allocation-free): singular values, condition numbers, finiteness.
#pragma once

#include <limits>

#include <Eigen/Core>
#include <Eigen/SVD>

namespace freewrist {

/// N x 3 row-major: one 3-vector per row, the layout of NumPy (N, 3) arrays.
using MatrixX3dRowMajor = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

namespace linalg {

/// Singular values of a 3x3 matrix, largest first. Non-finite input gives NaNs.
inline Eigen::Vector3d singular_values(const Eigen::Matrix3d& matrix) noexcept {
  if (!matrix.allFinite()) return Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
// GCC 12 reports a false "maybe-uninitialized" inside Eigen 3.4's JacobiSVD.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
  const Eigen::JacobiSVD<Eigen::Matrix3d, Eigen::NoQRPreconditioner> svd(matrix);
  Eigen::Vector3d values = svd.singularValues();
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
  return values;
}

/// 2-norm condition number; +inf when singular or non-finite.
inline double condition_number(const Eigen::Matrix3d& matrix) noexcept {
  const Eigen::Vector3d s = singular_values(matrix);
  if (!s.allFinite() || !(s(2) > 0.0)) return std::numeric_limits<double>::infinity();
  return s(0) / s(2);
}

}  // namespace linalg
}  // namespace freewrist
