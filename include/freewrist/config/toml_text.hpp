// What every TOML text passes before it is parsed: the scenario and gains
// loaders run these checks, and Python's tomllib readers (raw scenario data,
// sweep specs: freewrist.toml_files) call them through freewrist._core, so
// that one set of bounds holds for every TOML file the project reads.
// Configuration time: allocates and throws.
#pragma once

#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

/// How deep arrays and inline tables may nest, and how many parts a dotted key
/// or table name may have. Parsers recurse on nesting (cpptoml, tomllib) and
/// slow down on long dotted keys: a hostile file would overflow the stack or
/// hang. The shipped files nest 2 deep.
inline constexpr int kMaxTomlNesting = 64;
inline constexpr int kMaxTomlKeyParts = 64;

/// Throws ConfigFileError(source, "(syntax)", reason) when the text is not
/// UTF-8 or nests beyond the bounds above, naming the line and column.
void check_toml_text(const std::string& text, const std::string& source);

/// The whole file at path, read bounded (freewrist/bounded_read.hpp: a regular
/// file of at most 1 MiB, a path without NUL bytes) and checked by
/// check_toml_text; else ConfigFileError(path, "(file)", "not found" / "is a
/// directory, not a <what>" / ...) or (path, "(syntax)", ...).
std::string read_toml_file(const std::string& path, const std::string& what);

}  // namespace freewrist
