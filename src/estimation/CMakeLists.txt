# Estimators of the interaction matrix J (Eigen only; DESIGN.md §4).
