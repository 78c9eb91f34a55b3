#include "freewrist/estimation/reconstruction.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

namespace {

void require_finite_rows(const Eigen::Ref<const MatrixX3dRowMajor>& rows, const char* name) {
  for (Eigen::Index k = 0; k < rows.rows(); ++k)
    if (!rows.row(k).allFinite())
      throw ConfigError(std::string("reconstruct.") + name + ": row " + std::to_string(k) + " is not finite");
}

/// One-pass statistics of a sequence of norms, without a serial division per
/// sample: norms are buffered in blocks; each block gets an exact two-pass
/// mean and sum of squared deviations (in cache), and blocks are merged with
/// Chan's formula. No cancellation, and no second pass over the big arrays.
class NormStatistics {
 public:
  void add(double norm) noexcept {
    block_[fill_++] = norm;
    if (fill_ == kBlock) flush();
  }
  ReconstructionStatistics result() noexcept {
    flush();
    ReconstructionStatistics s;
    s.count = n_;
    if (n_ == 0) return s;
    const double n = static_cast<double>(n_);
    s.mean_m = mean_;
    s.std_m = std::sqrt(std::max(0.0, m2_ / n));
    s.rms_m = std::sqrt(sum_sq_ / n);
    s.max_m = max_;
    return s;
  }

 private:
  static constexpr int kBlock = 256;
  void flush() noexcept {
    if (fill_ == 0) return;
    double sum = 0.0;
    for (int i = 0; i < fill_; ++i) {
      sum += block_[i];
      sum_sq_ += block_[i] * block_[i];
      max_ = std::max(max_, block_[i]);
    }
    const double m = static_cast<double>(fill_);
    const double block_mean = sum / m;
    double block_m2 = 0.0;
    for (int i = 0; i < fill_; ++i) {
      const double d = block_[i] - block_mean;
      block_m2 += d * d;
    }
    const double n = static_cast<double>(n_);
    const double total = n + m;
    const double delta = block_mean - mean_;
    mean_ += delta * (m / total);
    m2_ += block_m2 + delta * delta * (n * m / total);
    n_ += fill_;
    fill_ = 0;
  }
  double block_[kBlock];
  int fill_ = 0;
  Eigen::Index n_ = 0;
  double mean_ = 0.0, m2_ = 0.0, sum_sq_ = 0.0, max_ = 0.0;
};

inline void store_J(MatrixX9dRowMajor& history, Eigen::Index k, const Eigen::Matrix3d& J) noexcept {
  double* row = history.data() + 9 * k;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) row[3 * i + j] = J(i, j);
}

}  // namespace

ReconstructionStatistics reconstruction_statistics(const Eigen::Ref<const MatrixX3dRowMajor>& error) noexcept {
  NormStatistics accumulator;
  for (Eigen::Index k = 0; k < error.rows(); ++k) accumulator.add(error.row(k).norm());
  return accumulator.result();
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
  // Statistics accumulate in the loop (a second pass over 2 x N x 3 doubles
  // would cost more than the estimator itself on long logs).
  NormStatistics post_stats, prior_stats;
  post_stats.add(0.0);
  prior_stats.add(0.0);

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
    const Eigen::Vector3d e_post = T - T_post;
    const Eigen::Vector3d e_prior = T - T_prior;
    out.error.row(k) = e_post.transpose();
    out.error_apriori.row(k) = e_prior.transpose();
    post_stats.add(e_post.norm());
    prior_stats.add(e_prior.norm());
    store_J(out.J_history, k, J);
    J_prev = J;
    W_prev = W;
  }
  out.statistics = post_stats.result();
  out.statistics_apriori = prior_stats.result();
}

Reconstruction reconstruct(JacobianEstimator& estimator, const Eigen::Ref<const MatrixX3dRowMajor>& I_W,
                           const Eigen::Ref<const MatrixX3dRowMajor>& I_T, bool reset) {
  Reconstruction out;
  reconstruct_into(estimator, I_W, I_T, out, reset);
  return out;
}

}  // namespace freewrist
