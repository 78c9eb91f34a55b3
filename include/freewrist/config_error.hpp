// The one exception type of the library: raised at construction and
// configuration time (never on the real-time path) for an invalid parameter.
// The message always names the offending field. In Python it is
// freewrist.ConfigError, a ValueError.
#pragma once

#include <stdexcept>

namespace freewrist {

class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace freewrist
