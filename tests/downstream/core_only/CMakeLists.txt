# A downstream consumer of freewrist::core alone: the controller and an
# estimator on a backend of its own, which is what a robot's process builds
# on. run_downstream_test.cmake checks that the executable holds no tissue,
# TOML, CAN or runner code.
cmake_minimum_required(VERSION 3.16)
project(freewrist_downstream_core LANGUAGES CXX)
find_package(freewrist 0.1 REQUIRED)
add_executable(downstream_core_process main.cpp)
target_link_libraries(downstream_core_process PRIVATE freewrist::core)
