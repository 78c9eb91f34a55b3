# The CANopen CiA 402 backend, its transports, the bus plan and the drives'
# configuration files (INI, EDS; docs/cia402.md). Layer: cia402.
# The simulated drives and the rig that puts them on the simulated arm are in sim/.
target_sources(freewrist_cia402 PRIVATE
  can_bits.cpp
  canopen.cpp
  cia402_backend.cpp
  cia402_config.cpp
  eds.cpp
  ini_reader.cpp
  in_process_bus.cpp
  socketcan_transport.cpp)
