target_sources(freewrist PRIVATE environment.cpp hand_guide.cpp sim_backend.cpp)
