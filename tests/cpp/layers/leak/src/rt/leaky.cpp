// A fixture of the layering test: the real-time runner reaching into the
// simulator through a relative path. check_layers.cmake must refuse it.
#include "../sim/toml_schema.hpp"
