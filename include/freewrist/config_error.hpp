// ConfigError: the library's exception, raised at construction and configuration
// time (never on the real-time path) for an invalid parameter; its message
// names the offending field. ConfigFileError, a ConfigError, also says where
// in which file. In Python: freewrist.ConfigError (a ValueError) and
// freewrist.ConfigFileError.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

namespace freewrist {

class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// An invalid configuration file: file (or label), field, reason. The message
/// is "<file>: <field>: <reason>". In Python: freewrist.ConfigFileError (a ValueError).
class ConfigFileError : public ConfigError {
 public:
  ConfigFileError(std::string file, std::string field, std::string reason)
      : ConfigError(file + ": " + field + ": " + reason),
        file_(std::move(file)),
        field_(std::move(field)),
        reason_(std::move(reason)) {}
  const std::string& file() const noexcept { return file_; }
  const std::string& field() const noexcept { return field_; }
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string file_, field_, reason_;
};

}  // namespace freewrist
