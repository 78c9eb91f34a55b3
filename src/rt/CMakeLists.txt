target_sources(freewrist PRIVATE sim_session.cpp tick_timing.cpp)
