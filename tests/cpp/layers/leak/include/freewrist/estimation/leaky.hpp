// A fixture of the layering test (ctest layering_detects_a_leak): an
// estimator header that reaches up into the simulator. check_layers.cmake
// must refuse it.
#pragma once

#include "freewrist/estimation/estimator.hpp"
#include "freewrist/sim/sim_backend.hpp"
