# CANopen CiA 402 backend, its transports and the simulated drives (docs/cia402.md).
target_sources(freewrist PRIVATE
  canopen.cpp
  cia402_backend.cpp
  cia402_config.cpp
  cia402_session.cpp
  drive_rig.cpp
  in_process_bus.cpp
  simulated_devices.cpp
  socketcan_transport.cpp)
