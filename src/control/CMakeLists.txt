target_sources(freewrist PRIVATE flight_recorder.cpp laws.cpp supervisor.cpp targeting.cpp tick_record.cpp)
