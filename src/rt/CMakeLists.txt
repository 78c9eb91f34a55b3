target_sources(freewrist PRIVATE cia402_session.cpp sim_session.cpp tick_timing.cpp)
# The real-time runner's parts (freewrist-rt, docs/rt.md) and the gains file.
target_sources(freewrist PRIVATE controller_config_file.cpp latency_histogram.cpp realtime.cpp rt_log.cpp rt_runner.cpp
                                 session_setup.cpp)
