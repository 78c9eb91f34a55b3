# Finds freewrist's dependencies. Shared by the build tree and by the installed
# package config, so that a downstream find_package(freewrist) sees the very
# same targets.
#
# Debian's orocos_kdl config exports no imported target, only the bare library
# name "orocos-kdl"; we wrap it in freewrist::orocos_kdl (docs/build.md).
include(CMakeFindDependencyMacro)

find_dependency(Eigen3 3.3 NO_MODULE)
find_dependency(orocos_kdl)

if(NOT TARGET freewrist::orocos_kdl)
  find_library(FREEWRIST_OROCOS_KDL_LIBRARY
    NAMES ${orocos_kdl_LIBRARIES} orocos-kdl
    HINTS ${orocos_kdl_LIBRARY_DIRS}
    REQUIRED)
  add_library(freewrist::orocos_kdl UNKNOWN IMPORTED)
  set_target_properties(freewrist::orocos_kdl PROPERTIES
    IMPORTED_LOCATION "${FREEWRIST_OROCOS_KDL_LIBRARY}"
    INTERFACE_LINK_LIBRARIES Eigen3::Eigen)
endif()
