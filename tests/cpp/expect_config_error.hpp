// A call that must throw ConfigError naming the field (and the reason, when given).
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

inline void expect_config_error(const std::function<void()>& make, const std::string& field,
                                const std::string& reason = "") {
  try {
    make();
    ADD_FAILURE() << "no ConfigError for " << field;
  } catch (const ConfigError& error) {
    const std::string what = error.what();
    EXPECT_NE(what.find(field), std::string::npos) << what;
    EXPECT_NE(what.find(reason), std::string::npos) << what;
  }
}

}  // namespace freewrist
