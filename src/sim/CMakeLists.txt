# The simulated robot (docs/tissue.md, docs/cia402.md). Layer: sim.
#   the arm's physics behind JointBackend, environments, the hand, fault injection
target_sources(freewrist_sim PRIVATE environment.cpp fault_injection.cpp hand_guide.cpp sim_backend.cpp)
#   the orifice simulator (tissue models) and its scenario files
target_sources(freewrist_sim PRIVATE tissue/elements.cpp tissue/tissue_environment.cpp scenario_file.cpp session_setup.cpp)
#   simulated CiA 402 drives and encoders, and the rig that puts them on the simulated arm
target_sources(freewrist_sim PRIVATE simulated_devices.cpp cia402_drive_rig.cpp)
#   sessions: the supervisor on the simulated arm, directly or through the CiA 402 stack
target_sources(freewrist_sim PRIVATE sim_session.cpp cia402_session.cpp)
