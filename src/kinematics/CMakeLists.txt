target_sources(freewrist PRIVATE kinematics.cpp)
