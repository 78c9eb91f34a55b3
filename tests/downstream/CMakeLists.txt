# A minimal downstream real-time process that links the installed freewrist.
cmake_minimum_required(VERSION 3.16)
project(freewrist_downstream LANGUAGES CXX)
find_package(freewrist 0.1 REQUIRED)
add_executable(downstream_rt_process main.cpp)
target_link_libraries(downstream_rt_process PRIVATE freewrist::freewrist)
