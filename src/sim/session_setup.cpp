#include "freewrist/sim/session_setup.hpp"
#include "freewrist/angles.hpp"

#include <cmath>


namespace freewrist {

TargetingWorkspace scenario_workspace(const LoadedScenario& scenario) {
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

}  // namespace freewrist
