# The real-time runner behind freewrist-rt (docs/rt.md): the loop, its log
# (CSV and MCAP, written on the log writer's thread) and the operating
# system's real-time settings. Layer: rt.
target_sources(freewrist_rt PRIVATE latency_histogram.cpp mcap_writer.cpp realtime.cpp rt_log.cpp rt_mcap.cpp
                                    rt_runner.cpp tick_timing.cpp)
