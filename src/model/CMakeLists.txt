target_sources(freewrist PRIVATE apollo_model.cpp)
