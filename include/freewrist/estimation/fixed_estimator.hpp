// Fixed lever arm / fixed RCM baseline: J never changes.
//
// The paper compares its estimators against it (Figure 8: diag(-1.55, 1,
// -1.55), the fixed RCM of Eq. 16). update() screens the sample like every
// estimator (non-finite -> kRejected, |dW| < r_eps -> kSkipped), records the
// innovation |dT - J dW| for the health record, and otherwise returns
// kUpdated (the sample was accepted) with J unchanged.
#pragma once

#include "freewrist/estimation/estimator.hpp"

namespace freewrist {

class FixedEstimator final : public JacobianEstimator {
 public:
  /// Throws ConfigError for a non-finite, singular or ill-conditioned J0.
  explicit FixedEstimator(const Eigen::Matrix3d& J0, double r_eps = kDefaultREps, const EstimatorLimits& limits = {});

  const char* name() const noexcept override { return "fixed"; }
  EstimatorStatus update(const Eigen::Vector3d& I_dW, const Eigen::Vector3d& I_dT) noexcept override;
  std::unique_ptr<JacobianEstimator> clone() const override;
};

}  // namespace freewrist
