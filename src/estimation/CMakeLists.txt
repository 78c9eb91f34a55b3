# Estimators of the interaction matrix J (Eigen only; DESIGN.md §4).
# One file per estimator; the interface and shared guards in estimator.cpp.
target_sources(freewrist PRIVATE
  estimator.cpp
  fixed_estimator.cpp
  alam_estimator.cpp
  broyden_estimator.cpp
  rls_estimator.cpp
  kalman_estimator.cpp
  leaky_broyden_estimator.cpp
  fulcrum_estimator.cpp
  insertion_frame.cpp
  reconstruction.cpp)
