target_sources(freewrist PRIVATE environment.cpp fault_injection.cpp hand_guide.cpp sim_backend.cpp)
# The orifice simulator (tissue models), DESIGN.md §5.
target_sources(freewrist PRIVATE tissue/elements.cpp tissue/tissue_environment.cpp)
