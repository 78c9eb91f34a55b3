target_sources(freewrist PRIVATE joint_backend.cpp scripted_backend.cpp)
add_subdirectory(cia402)
