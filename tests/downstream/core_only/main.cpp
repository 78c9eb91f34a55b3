// Links freewrist::core alone from an installed tree: one second of the 1 kHz
// tick, an estimator attached, on the scripted backend (no hardware, no
// simulator) while the arm drifts away and back: LOCKED throughout, with a
// finite, bounded torque.
#include <cmath>
#include <cstdio>

#include <freewrist/control/supervisor.hpp>
#include <freewrist/estimation/broyden_estimator.hpp>
#include <freewrist/hal/scripted_backend.hpp>

int main() {
  freewrist::ScriptedBackend backend;
  freewrist::Supervisor supervisor(backend, freewrist::ApolloModel{}, freewrist::ControllerConfig{});
  freewrist::BroydenEstimator broyden(freewrist::paper_initial_J());
  supervisor.attach_estimator(&broyden);
  if (supervisor.enable(0.0) != freewrist::CommandStatus::kAccepted) return 1;
  for (int k = 1; k <= 1000; ++k) {
    backend.scripted_state.q_active(0) += k <= 500 ? 2e-6 : -2e-6;  // the arm drifts away and back
    if (supervisor.tick(k * 1e-3) == freewrist::TickStatus::kFault) return 2;
  }
  const Eigen::Vector3d tau = backend.last_command().tau_active;
  std::printf("LOCKED for 1 s on the scripted backend: torque (%.3g, %.3g, %.3g) N m\n", tau(0), tau(1), tau(2));
  if (!tau.allFinite() || !(tau.norm() < 1e3)) return 3;
  if (supervisor.mode() != freewrist::Mode::kLocked) return 4;
  std::printf("core-only OK\n");
  return 0;
}
