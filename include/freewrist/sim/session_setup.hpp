// What a session on the robot or the simulator is assembled from, shared by
// the real-time runner (freewrist-rt) and Python: a scenario's targeting
// workspace (the estimators by name: estimation/estimator_registry.hpp).
// Configuration time only.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/control/targeting.hpp"
#include "freewrist/estimation/estimator.hpp"
#include "freewrist/sim/scenario_file.hpp"

namespace freewrist {

/// Where tip targets may be in a scenario: the [workspace] cone (defaults:
/// the paper's 40 deg cone, 0.2 m deep, no tip limit) with its apex at the
/// orifice point (the patient frame's origin) and its axis y_P, the tip's
/// mobility centred on the nominal tip. Throws ConfigError for an invalid one.
TargetingWorkspace scenario_workspace(const LoadedScenario& scenario);

}  // namespace freewrist
