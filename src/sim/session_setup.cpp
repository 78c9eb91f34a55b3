#include "freewrist/sim/session_setup.hpp"

#include <cmath>

#include "freewrist/estimation/estimation.hpp"

namespace freewrist {

TargetingWorkspace scenario_workspace(const LoadedScenario& scenario) {
  constexpr double kPi = 3.14159265358979323846;
  const ScenarioSpec::Workspace spec = scenario.spec.workspace.value_or(ScenarioSpec::Workspace{});
  TargetingWorkspace ws;
  ws.O_apex = scenario.frame.origin;
  ws.O_axis = scenario.frame.R_OP.col(1);
  ws.half_angle_rad = spec.cone_half_angle_deg * kPi / 180.0;
  ws.max_depth_m = spec.max_depth_m;
  ws.O_tip_rest = scenario.nominal_wrist + scenario.probe_length_m * scenario.nominal_axis;
  ws.tip_mobility_radius_m = spec.tip_mobility_radius_m;
  ws.validate();
  return ws;
}

std::vector<std::string> estimator_names() {
  return {"fixed", "alam", "broyden", "rls", "kalman", "leaky-broyden", "fulcrum", "tissue-motion", "none"};
}

std::unique_ptr<JacobianEstimator> make_estimator(const std::string& name, const Eigen::Matrix3d& I_J0) {
  if (name == "none") return nullptr;
  if (name == "fixed") return std::make_unique<FixedEstimator>(I_J0);
  if (name == "alam") return std::make_unique<AdaptiveLeverArmEstimator>(I_J0);
  if (name == "broyden") return std::make_unique<BroydenEstimator>(I_J0);
  if (name == "rls") return std::make_unique<RlsEstimator>(I_J0);
  if (name == "kalman") return std::make_unique<KalmanEstimator>(I_J0);
  if (name == "leaky-broyden") return std::make_unique<LeakyBroydenEstimator>(I_J0);
  if (name == "fulcrum") return std::make_unique<FulcrumEstimator>(I_J0);
  if (name == "tissue-motion") return std::make_unique<TissueMotionEstimator>(I_J0);
  std::string list;
  for (const std::string& n : estimator_names()) list += (list.empty() ? "" : ", ") + n;
  throw ConfigError("estimator: unknown '" + name + "' (expected one of " + list + ")");
}

}  // namespace freewrist
