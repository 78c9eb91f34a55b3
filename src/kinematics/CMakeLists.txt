# Kinematics and dynamics of the arm, and the insertion frame (docs/model.md). Layer: core.
# KDL builds the chains (kdl_chains.cpp, private); the queries are fixed-size recursions.
target_sources(freewrist_core PRIVATE kinematics.cpp kdl_chains.cpp insertion_frame.cpp)
