// pi, once, and degrees to radians (the library works in radians; docs and
// scenario files give some angles in degrees).
#pragma once

#include <Eigen/Core>

namespace freewrist {

inline constexpr double kPi = EIGEN_PI;

constexpr double degrees_to_radians(double degrees) { return degrees * kPi / 180.0; }

}  // namespace freewrist
