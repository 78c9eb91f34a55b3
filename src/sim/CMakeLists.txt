target_sources(freewrist PRIVATE environment.cpp fault_injection.cpp hand_guide.cpp sim_backend.cpp)
# Simulated CiA 402 drives on the simulated arm (docs/cia402.md).
target_sources(freewrist PRIVATE cia402_drive_rig.cpp)
# The orifice simulator (tissue models), DESIGN.md §5.
target_sources(freewrist PRIVATE tissue/elements.cpp tissue/tissue_environment.cpp)
# Scenario files (TOML, cpptoml): parsed, validated and built here for Python and freewrist-rt.
target_sources(freewrist PRIVATE scenario_file.cpp toml_schema.cpp)
