// The estimators of J by name: the one registry that freewrist-rt, the Python
// bindings (freewrist.make_estimator), replay and the studies all use, so that
// each estimator has one name everywhere. Configuration time only.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/estimation/estimator.hpp"
#include "freewrist/estimation/tissue_motion_estimator.hpp"

namespace freewrist {

/// Parameters by the names the factories take; unset: the estimator's own
/// default. A parameter an estimator does not have is ignored (one set of
/// parameters, such as the paper's, configures every estimator).
struct EstimatorParameters {
  std::optional<double> r_eps;              // every estimator: the dead zone on |dW| (m)
  std::optional<double> alpha;              // broyden, leaky-broyden
  std::optional<double> lam;                // alam: lambda
  std::optional<int> alam_window;           // alam: samples per lever-arm fit
  std::optional<double> forgetting;         // rls
  std::optional<double> process_noise;      // kalman
  std::optional<double> measurement_noise;  // kalman
  std::optional<double> leak;               // leaky-broyden
  std::optional<int> fulcrum_window;        // fulcrum
  std::optional<TissueMotionConfig> tissue_motion;  // tissue-motion
};

/// Every estimator's name: fixed, alam, broyden, rls, kalman, leaky-broyden,
/// fulcrum, tissue-motion.
const std::vector<std::string>& estimator_names();

/// A new estimator by name, J0 in the insertion frame. ConfigError for an
/// unknown name (listing the known ones) or an out-of-range parameter
/// (named by the estimator's constructor).
std::unique_ptr<JacobianEstimator> make_estimator(const std::string& name, const Eigen::Matrix3d& I_J0,
                                                  const EstimatorParameters& parameters = {});

}  // namespace freewrist
