# The hardware abstraction (JointBackend) and the scripted test backend. Layer: core.
target_sources(freewrist_core PRIVATE joint_backend.cpp scripted_backend.cpp)
add_subdirectory(cia402)
