# The supervisor (modes, monitors, the 1 kHz tick), the control laws, tip
# targeting, the tick record and the flight recorder (docs/control.md). Layer: core.
target_sources(freewrist_core PRIVATE flight_recorder.cpp laws.cpp safety_monitor.cpp supervisor.cpp targeting.cpp
                                      tick_record.cpp tip_move_controller.cpp)
