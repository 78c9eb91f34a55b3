// The plants freewrist-rt drives, by name (also those of the Python
// freewrist.run_rt_session, which runs the same session): the simulated arm,
// the simulated CiA 402 stack, and a robot's CiA 402 drives on SocketCAN.
// Configuration time: allocates and throws ConfigError.
#pragma once

#include <memory>
#include <string>

#include <Eigen/Core>

#include "freewrist/hal/cia402/cia402_config.hpp"
#include "freewrist/rt/rt_runner.hpp"
#include "freewrist/sim/environment.hpp"
#include "freewrist/sim/sim_backend.hpp"

namespace freewrist {

/// The plant of a backend spec:
///   "sim"               SimBackend (plant, environment: nullptr = free space);
///   "cia402-sim"        Cia402Backend over an in-process CAN bus to the
///                       simulated drives and encoders around the same physics;
///   "cia402:<iface>"    Cia402Backend over SocketCAN on <iface> (a real robot).
/// ConfigError for an unknown spec, a bad configuration, or a CAN interface
/// that cannot be opened (the message says why).
std::unique_ptr<RtPlant> make_plant(const std::string& backend, const SimBackendConfig& plant,
                                    std::shared_ptr<WristEnvironment> environment,
                                    const Cia402Config& cia402 = Cia402Config::apollo());

/// "sim" and "cia402-sim": the plants with a simulated arm (and a simulated hand).
bool is_simulated_backend(const std::string& backend);

/// For a simulated plant: environment (nullptr: free space along the nominal
/// probe axis) with the script's hand gripping the probe at O_W_start, or
/// environment itself when the script has no hand.
std::shared_ptr<WristEnvironment> with_hand(const SessionScript& script, std::shared_ptr<WristEnvironment> environment,
                                            const Eigen::Vector3d& O_W_start);

}  // namespace freewrist
