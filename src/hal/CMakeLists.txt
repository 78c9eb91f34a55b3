target_sources(freewrist PRIVATE joint_backend.cpp)
