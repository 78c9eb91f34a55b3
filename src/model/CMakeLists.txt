# The robot model (DH table, masses, limits; docs/model.md) and its URDF export. Layer: core.
target_sources(freewrist_core PRIVATE apollo_model.cpp urdf.cpp)
