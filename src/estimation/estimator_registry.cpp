#include "freewrist/estimation/estimator_registry.hpp"

#include "freewrist/config_error.hpp"
#include "freewrist/estimation/estimation.hpp"

namespace freewrist {

const std::vector<std::string>& estimator_names() {
  static const std::vector<std::string> names = {"fixed",  "alam",          "broyden", "rls",
                                                 "kalman", "leaky-broyden", "fulcrum", "tissue-motion"};
  return names;
}

std::unique_ptr<JacobianEstimator> make_estimator(const std::string& name, const Eigen::Matrix3d& I_J0,
                                                  const EstimatorParameters& p) {
  const double r_eps = p.r_eps.value_or(kDefaultREps);
  if (name == "fixed") return std::make_unique<FixedEstimator>(I_J0, r_eps);
  if (name == "alam")
    return std::make_unique<AdaptiveLeverArmEstimator>(I_J0, p.lam.value_or(AdaptiveLeverArmEstimator::kDefaultLambda),
                                                       r_eps,
                                                       p.alam_window.value_or(AdaptiveLeverArmEstimator::kDefaultWindow));
  if (name == "broyden")
    return std::make_unique<BroydenEstimator>(I_J0, p.alpha.value_or(BroydenEstimator::kDefaultAlpha), r_eps);
  if (name == "rls")
    return std::make_unique<RlsEstimator>(I_J0, p.forgetting.value_or(RlsEstimator::kDefaultForgetting),
                                          RlsEstimator::kDefaultP0, r_eps);
  if (name == "kalman")
    return std::make_unique<KalmanEstimator>(I_J0, p.process_noise.value_or(KalmanEstimator::kDefaultProcessNoise),
                                             p.measurement_noise.value_or(KalmanEstimator::kDefaultMeasurementNoise),
                                             KalmanEstimator::kDefaultP0, r_eps);
  if (name == "leaky-broyden")
    return std::make_unique<LeakyBroydenEstimator>(I_J0, p.alpha.value_or(LeakyBroydenEstimator::kDefaultAlpha),
                                                   p.leak.value_or(LeakyBroydenEstimator::kDefaultLeak), r_eps);
  if (name == "fulcrum")
    return std::make_unique<FulcrumEstimator>(I_J0, p.fulcrum_window.value_or(FulcrumEstimator::kDefaultWindow), r_eps);
  if (name == "tissue-motion")
    return std::make_unique<TissueMotionEstimator>(I_J0, p.tissue_motion.value_or(TissueMotionConfig{}), r_eps);
  std::string known;
  for (const std::string& n : estimator_names()) known += (known.empty() ? "" : ", ") + n;
  throw ConfigError("estimator: unknown '" + name + "' (expected one of " + known + ")");
}

}  // namespace freewrist
