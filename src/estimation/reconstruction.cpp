#include "freewrist/estimation/reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "freewrist/model/apollo_model.hpp"

namespace freewrist {

namespace {

void require_finite_rows(const Eigen::Ref<const MatrixX3dRowMajor>& rows, const char* name) {
  for (Eigen::Index k = 0; k < rows.rows(); ++k)
    if (!rows.row(k).allFinite())
      throw ConfigError(std::string("reconstruct.") + name + ": row " + std::to_string(k) + " is not finite");
}

inline void store_J(MatrixX9dRowMajor& history, Eigen::Index k, const Eigen::Matrix3d& J) noexcept {
  double* row = history.data() + 9 * k;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) row[3 * i + j] = J(i, j);
}

}  // namespace

ReconstructionStatistics reconstruction_statistics(const Eigen::Ref<const MatrixX3dRowMajor>& error) noexcept {
  ReconstructionStatistics s;
  s.count = error.rows();
  if (s.count == 0) return s;
  double sum = 0.0, sum_sq = 0.0, max = 0.0;
  for (Eigen::Index k = 0; k < s.count; ++k) {
    const double sq = error.row(k).squaredNorm();
    const double norm = std::sqrt(sq);
    sum += norm;
    sum_sq += sq;
    max = std::max(max, norm);
  }
  const double n = static_cast<double>(s.count);
  s.mean_m = sum / n;
  s.rms_m = std::sqrt(sum_sq / n);
  // Two-pass standard deviation (sum of squares minus mean^2 cancels badly).
  double dev_sq = 0.0;
  for (Eigen::Index k = 0; k < s.count; ++k) {
    const double dev = error.row(k).norm() - s.mean_m;
    dev_sq += dev * dev;
  }
  s.std_m = std::sqrt(dev_sq / n);
  s.max_m = max;
  return s;
}

void Reconstruction::resize(Eigen::Index n) {
  T_rec.resize(n, 3);
  error.resize(n, 3);
  T_rec_apriori.resize(n, 3);
  error_apriori.resize(n, 3);
  J_history.resize(n, 9);
  status.resize(static_cast<std::size_t>(n));
}

Eigen::Matrix3d Reconstruction::J(Eigen::Index k) const {
  Eigen::Matrix3d out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out(i, j) = J_history(k, 3 * i + j);
  return out;
}

void reconstruct_into(JacobianEstimator& estimator, const Eigen::Ref<const MatrixX3dRowMajor>& I_W,
                      const Eigen::Ref<const MatrixX3dRowMajor>& I_T, Reconstruction& out, bool reset) {
  if (I_W.rows() != I_T.rows())
    throw ConfigError("reconstruct.T: expected as many rows as W (" + std::to_string(I_W.rows()) + "), got " +
                      std::to_string(I_T.rows()));
  if (I_W.rows() < 1) throw ConfigError("reconstruct.W: needs at least one sample");
  require_finite_rows(I_W, "W");
  require_finite_rows(I_T, "T");
  const Eigen::Index n = I_W.rows();
  out.resize(n);

  if (reset)
    estimator.reset();
  else
    estimator.begin_sequence();

  Eigen::Vector3d W_prev = I_W.row(0).transpose();
  Eigen::Vector3d T_post = I_T.row(0).transpose();
  Eigen::Vector3d T_prior = T_post;
  out.status[0] = estimator.update_absolute(W_prev, T_post);
  Eigen::Matrix3d J_prev = estimator.J();
  out.T_rec.row(0) = T_post.transpose();
  out.T_rec_apriori.row(0) = T_prior.transpose();
  out.error.row(0).setZero();
  out.error_apriori.row(0).setZero();
  store_J(out.J_history, 0, J_prev);

  for (Eigen::Index k = 1; k < n; ++k) {
    const Eigen::Vector3d W = I_W.row(k).transpose();
    const Eigen::Vector3d T = I_T.row(k).transpose();
    out.status[static_cast<std::size_t>(k)] = estimator.update_absolute(W, T);
    const Eigen::Matrix3d& J = estimator.J();
    const Eigen::Vector3d dW = W - W_prev;
    T_post += J * dW;        // J_k dW_k (a posteriori)
    T_prior += J_prev * dW;  // J_{k-1} dW_k (a priori)
    out.T_rec.row(k) = T_post.transpose();
    out.T_rec_apriori.row(k) = T_prior.transpose();
    out.error.row(k) = (T - T_post).transpose();
    out.error_apriori.row(k) = (T - T_prior).transpose();
    store_J(out.J_history, k, J);
    J_prev = J;
    W_prev = W;
  }
  out.statistics = reconstruction_statistics(out.error);
  out.statistics_apriori = reconstruction_statistics(out.error_apriori);
}

Reconstruction reconstruct(JacobianEstimator& estimator, const Eigen::Ref<const MatrixX3dRowMajor>& I_W,
                           const Eigen::Ref<const MatrixX3dRowMajor>& I_T, bool reset) {
  Reconstruction out;
  reconstruct_into(estimator, I_W, I_T, out, reset);
  return out;
}

}  // namespace freewrist
