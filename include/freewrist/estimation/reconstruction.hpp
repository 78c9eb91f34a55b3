// How the paper scores an estimator on recorded W, T (Section 3, Algorithms 1-2):
// run it over the samples and rebuild the tip from W alone.
//
//   a posteriori (as the paper prints it): T_rec[0] = T[0]; for k >= 1:
//     update with dW_k, dT_k, then T_rec[k] = T_rec[k-1] + J_k dW_k
//   a priori (what a controller really has): T_rec_apriori[k] = T_rec_apriori[k-1] + J_{k-1} dW_k
//   error = T - T_rec (both), statistics of ||error|| per sample.
//
// Samples are 10 ms apart (the estimators' r_eps is per sample) and in the
// insertion frame. The estimator is driven through update_absolute(), so the
// fulcrum estimator gets the probe axis; status[0] is kPrimed.
//
// State: reconstruct() runs on the estimator it is given and leaves it in
// its final state (J() == J_history[N-1]). With reset = true (default) it
// first calls estimator.reset() (J0, cleared windows/covariances/counters),
// so two runs on the same data give the same result; with reset = false it
// continues from the current J (warm start) and only forgets the stored
// absolute sample (begin_sequence()). Clone the estimator to keep the original.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "freewrist/linalg.hpp"

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

using MatrixX9dRowMajor = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;

/// Statistics of the per-sample error norm ||e_k|| over all N samples
/// (k = 0 included, where the error is 0 by construction). Metres.
struct ReconstructionStatistics {
  Eigen::Index count = 0;
  double mean_m = 0.0;  // mean of ||e_k||     (the paper's "mean")
  double std_m = 0.0;   // population standard deviation of ||e_k|| (the paper's "std")
  double rms_m = 0.0;   // sqrt(mean ||e_k||^2)
  double max_m = 0.0;   // max ||e_k||
};

/// Statistics of the rows of an (N, 3) error array (count 0 and zeros when N = 0).
ReconstructionStatistics reconstruction_statistics(const Eigen::Ref<const MatrixX3dRowMajor>& error) noexcept;

struct Reconstruction {
  MatrixX3dRowMajor T_rec;          // a posteriori reconstruction (paper)
  MatrixX3dRowMajor error;          // T - T_rec
  MatrixX3dRowMajor T_rec_apriori;  // with J_{k-1}
  MatrixX3dRowMajor error_apriori;  // T - T_rec_apriori
  /// Row k: J_k after sample k, row-major (J_history(k, 3 i + j) = J_k(i, j)).
  MatrixX9dRowMajor J_history;
  std::vector<EstimatorStatus> status;
  ReconstructionStatistics statistics;
  ReconstructionStatistics statistics_apriori;

  Eigen::Index size() const noexcept { return T_rec.rows(); }
  /// Sizes every array for n samples (allocates only when n changes).
  void resize(Eigen::Index n);
  Eigen::Matrix3d J(Eigen::Index k) const;
};

/// Batch reconstruction into a preallocated result (no allocation when out
/// already has N rows). Throws ConfigError when W and T differ in shape, are
/// empty or hold a non-finite value (the message names the array and row).
void reconstruct_into(JacobianEstimator& estimator, const Eigen::Ref<const MatrixX3dRowMajor>& I_W,
                      const Eigen::Ref<const MatrixX3dRowMajor>& I_T, Reconstruction& out, bool reset = true);
Reconstruction reconstruct(JacobianEstimator& estimator, const Eigen::Ref<const MatrixX3dRowMajor>& I_W,
                           const Eigen::Ref<const MatrixX3dRowMajor>& I_T, bool reset = true);

}  // namespace freewrist
