target_sources(freewrist PRIVATE laws.cpp supervisor.cpp targeting.cpp)
