target_sources(freewrist PRIVATE sim_session.cpp)
