// Links freewrist::freewrist from an installed tree and runs one second of
// the 1 kHz loop on the simulated backend: the shape of a robot's process.
#include <cmath>
#include <cstdio>

#include <freewrist/control/supervisor.hpp>
#include <freewrist/sim/sim_backend.hpp>

int main() {
  freewrist::SimBackend backend{freewrist::SimBackendConfig{}};
  freewrist::Supervisor supervisor(backend, freewrist::ApolloModel{}, freewrist::ControllerConfig{});
  if (supervisor.enable(0.0) != freewrist::CommandStatus::kAccepted) return 1;
  const Eigen::Vector3d W0 = supervisor.last_tick().O_W;
  for (int k = 1; k <= 1000; ++k) {
    if (supervisor.tick(k * 1e-3) == freewrist::TickStatus::kFault) return 2;
  }
  const double drift = (supervisor.last_tick().O_W - W0).norm();
  std::printf("LOCKED for 1 s, W drift %.3g m\n", drift);
  if (!(drift < 1e-4)) return 3;
  std::printf("downstream OK\n");
  return 0;
}
