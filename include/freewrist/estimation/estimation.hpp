// Every estimator of the interaction matrix J and the paper's reconstruction,
// in one include. See estimator.hpp for the interface.
#pragma once

#include "freewrist/estimation/alam_estimator.hpp"
#include "freewrist/estimation/broyden_estimator.hpp"
#include "freewrist/estimation/estimator.hpp"
#include "freewrist/estimation/estimator_registry.hpp"
#include "freewrist/estimation/fixed_estimator.hpp"
#include "freewrist/estimation/fulcrum_estimator.hpp"
#include "freewrist/estimation/kalman_estimator.hpp"
#include "freewrist/estimation/leaky_broyden_estimator.hpp"
#include "freewrist/estimation/reconstruction.hpp"
#include "freewrist/estimation/rls_estimator.hpp"
#include "freewrist/estimation/tissue_motion_estimator.hpp"
