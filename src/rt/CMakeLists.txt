# The real-time runner behind freewrist-rt (docs/rt.md): the loop, its log and
# the operating system's real-time settings. Layer: rt.
target_sources(freewrist_rt PRIVATE latency_histogram.cpp realtime.cpp rt_log.cpp rt_runner.cpp tick_timing.cpp)
