// The orifice simulator (docs/tissue.md): tissue elements and the environment
// that finds the probe's equilibrium among them. See docs/tissue.md.
#pragma once

#include "freewrist/sim/tissue/element.hpp"
#include "freewrist/sim/tissue/elements.hpp"
#include "freewrist/sim/tissue/tissue_environment.hpp"
