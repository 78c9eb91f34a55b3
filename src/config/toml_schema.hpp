// Private to the library: reading a TOML document (cpptoml) against a small
// declarative schema, with errors that name the file, the field (a dotted
// path such as ring[1].stiffness_n_m[0]) and the reason. Shared by the
// scenario files (sim/scenario_file.hpp) and the controller gains file
// (config/controller_config_file.hpp). Configuration time only: allocates and
// throws.
//
// The rules (they were freewrist.scenarios.schema in Python before the
// loader moved here, and the messages are the same):
//   - a table lists its allowed keys: any other key is "unknown key (allowed
//     here: ...)", checked before the table's fields;
//   - a required field or table that is missing is "missing (required)" /
//     "missing table (required)"; an optional one takes its default;
//   - a number is an integer or a float, never a boolean, and finite; an
//     integer field refuses a float; bounds are >=, > or <= with %g values;
//   - a vector is a list of exactly n numbers, each checked at path[i].
// cpptoml keeps a table's keys sorted, not in file order: when a table holds
// several unknown keys, the first in alphabetical order is reported.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "freewrist/config/toml_text.hpp"

#ifndef CPPTOML_USE_MAP
#define CPPTOML_USE_MAP  // sorted keys (only this header includes cpptoml.h)
#endif
#include <cpptoml.h>

namespace freewrist {
namespace toml_schema {

using Node = std::shared_ptr<cpptoml::base>;
using Table = std::shared_ptr<cpptoml::table>;

/// Throws the error type of the document (file, field, reason).
using Thrower = void (*)(const std::string& file, const std::string& field, const std::string& reason);

/// The value as Python's repr() would print the same data (for "got ..." in messages).
std::string repr(const Node& value);
/// A number as Python's f"{x:g}".
std::string format_g(double value);
/// The shortest text that reads back as the same double, as a TOML float (1.0, 0.001, 1e-10, inf).
std::string format_float(double value);

/// Bounds and default of a number.
struct Num {
  bool required = false;
  double fallback = 0.0;  // used when not required and missing
  bool has_fallback = true;
  bool integer = false;
  bool has_min = false, min_exclusive = false, has_max = false;
  double min = 0.0, max = 0.0;

  static Num req() {
    Num n;
    n.required = true;
    n.has_fallback = false;
    return n;
  }
  static Num opt(double fallback) {
    Num n;
    n.fallback = fallback;
    return n;
  }
  /// Optional without a default (None in the normalised document).
  static Num none() {
    Num n;
    n.has_fallback = false;
    return n;
  }
  Num& at_least(double v) {
    has_min = true;
    min = v;
    min_exclusive = false;
    return *this;
  }
  Num& above(double v) {
    has_min = true;
    min = v;
    min_exclusive = true;
    return *this;
  }
  Num& at_most(double v) {
    has_max = true;
    max = v;
    return *this;
  }
  Num& whole() {
    integer = true;
    return *this;
  }
};

class Reader {
 public:
  Reader(std::string file, Thrower thrower) : file_(std::move(file)), thrower_(thrower) {}
  const std::string& file() const { return file_; }

  [[noreturn]] void fail(const std::string& field, const std::string& reason) const;

  /// Parses TOML text; a syntax error is (file, "(syntax)", message), and so is
/// a text that fails check_toml_text's bounds (config/toml_text.hpp).
  Table parse(const std::string& text) const;

  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

  /// value must be a table holding only `allowed` keys (in the schema's order, for the message).
  Table table(const Node& value, const std::string& path, const std::vector<std::string>& allowed) const;
  /// The sub-table `key` of t: nullptr when missing and optional.
  Table sub_table(const Table& t, const std::string& path, const std::string& key, bool required,
                  const std::vector<std::string>& allowed) const;
  /// An array of tables [[key]] (an empty plain array counts as none).
  std::vector<Table> table_array(const Table& t, const std::string& path, const std::string& key) const;

  /// A number; nullopt when missing with no default.
  std::optional<double> number(const Table& t, const std::string& path, const std::string& key, const Num& spec) const;
  /// A number that always has a value (required, or with a default).
  double value(const Table& t, const std::string& path, const std::string& key, const Num& spec) const {
    return *number(t, path, key, spec);
  }
  /// Checks one number node at path (bounds of spec).
  double number_node(const Node& node, const std::string& path, const Num& spec) const;

  std::optional<std::string> string(const Table& t, const std::string& path, const std::string& key, bool required,
                                    const std::optional<std::string>& fallback = std::nullopt,
                                    const std::vector<std::string>& choices = {}) const;

  /// A boolean (true / false, never a number); the fallback when missing and optional.
  std::optional<bool> boolean(const Table& t, const std::string& path, const std::string& key, bool required,
                              const std::optional<bool>& fallback = std::nullopt) const;

  /// A list of 3 numbers, each checked with item (required, or the fallback when given).
  std::optional<Eigen::Vector3d> vector3(const Table& t, const std::string& path, const std::string& key, bool required,
                                         const std::optional<Eigen::Vector3d>& fallback = std::nullopt,
                                         const Num& item = Num::req()) const;
  Eigen::Vector3d vector3_node(const Node& node, const std::string& path, const Num& item) const;

  /// [a, b, c] (a diagonal; items checked with diagonal_item) or a 3x3 list of
  /// lists, symmetric within 1e-9 relative, diagonal >= 0 when nonnegative_diagonal.
  Eigen::Matrix3d matrix3(const Node& node, const std::string& path, const Num& diagonal_item, bool symmetric,
                          bool nonnegative_diagonal, const std::string& shape_message, bool* was_diagonal) const;

 private:
  std::string file_;
  Thrower thrower_;
};

/// The whole file as a string, read bounded (freewrist/bounded_read.hpp: a
/// regular file of at most 1 MiB, a path without NUL bytes); else (file,
/// "(file)", "not found" / "is a directory, not a <what>" / ...).
std::string read_text_file(const std::string& path, Thrower thrower, const char* what);

}  // namespace toml_schema
}  // namespace freewrist
