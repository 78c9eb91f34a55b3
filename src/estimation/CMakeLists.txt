# Estimators of the interaction matrix J (Eigen only; docs/estimation.md). Layer: core.
# One file per estimator; the interface and shared guards in estimator.cpp.
target_sources(freewrist_core PRIVATE
  estimator.cpp
  fixed_estimator.cpp
  alam_estimator.cpp
  broyden_estimator.cpp
  rls_estimator.cpp
  kalman_estimator.cpp
  leaky_broyden_estimator.cpp
  fulcrum_estimator.cpp
  tissue_motion_estimator.cpp
  estimator_registry.cpp
  reconstruction.cpp)
