target_sources(freewrist PRIVATE sim_session.cpp tick_timing.cpp)
# The gains file, and what a session is assembled from (scenario workspace, estimators by name).
target_sources(freewrist PRIVATE controller_config_file.cpp session_setup.cpp)
