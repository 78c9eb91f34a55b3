target_sources(freewrist PRIVATE environment.cpp sim_backend.cpp)
