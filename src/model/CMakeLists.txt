# The robot model (DH table, masses, limits; docs/model.md). Layer: core.
target_sources(freewrist_core PRIVATE apollo_model.cpp)
