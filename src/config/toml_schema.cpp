#include "toml_schema.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "freewrist/bounded_read.hpp"

namespace freewrist {
namespace toml_schema {
namespace {

bool is_int(const Node& n) { return n && n->is_value() && n->as<std::int64_t>() != nullptr; }
bool is_bool(const Node& n) { return n && n->is_value() && n->as<bool>() != nullptr; }
bool is_float(const Node& n) {
  // cpptoml's as<double>() also converts integers: ask for a float value itself.
  return n && n->is_value() && std::dynamic_pointer_cast<cpptoml::value<double>>(n) != nullptr;
}
bool is_number(const Node& n) { return is_int(n) || is_float(n); }

std::string line_and_column(const std::string& text, std::size_t at) {
  std::size_t line = 1, column = 1;
  for (std::size_t k = 0; k < at && k < text.size(); ++k) {
    if (text[k] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return "line " + std::to_string(line) + ", column " + std::to_string(column);
}

/// Empty, or where the text stops being UTF-8 (TOML documents are UTF-8).
std::string utf8_failure(const std::string& text) {
  const std::size_t n = text.size();
  std::size_t i = 0;
  while (i < n) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t length = 0;
    std::uint32_t code = 0;
    if ((c & 0xE0) == 0xC0) {
      length = 2;
      code = c & 0x1F;
    } else if ((c & 0xF0) == 0xE0) {
      length = 3;
      code = c & 0x0F;
    } else if ((c & 0xF8) == 0xF0) {
      length = 4;
      code = c & 0x07;
    }
    bool valid = length != 0 && i + length <= n;
    for (std::size_t k = 1; valid && k < length; ++k) {
      const auto continuation = static_cast<unsigned char>(text[i + k]);
      valid = (continuation & 0xC0) == 0x80;
      code = (code << 6) | (continuation & 0x3F);
    }
    // Overlong forms, surrogates and code points beyond U+10FFFF are not UTF-8 either.
    valid = valid && !(length == 2 && code < 0x80) && !(length == 3 && code < 0x800) &&
            !(length == 4 && code < 0x10000) && code <= 0x10FFFF && !(code >= 0xD800 && code <= 0xDFFF);
    if (!valid) {
      char byte[8];
      std::snprintf(byte, sizeof byte, "0x%02x", c);
      return std::string("not UTF-8 (a TOML file is): byte ") + byte + " at " + line_and_column(text, i);
    }
    i += length;
  }
  return {};
}

/// Empty, or where the text nests arrays and inline tables more than
/// kMaxTomlNesting deep or has a dotted key of more than kMaxTomlKeyParts
/// parts. cpptoml parses (and frees) nesting by recursion: a deep document
/// would overflow the stack. A scan that knows TOML's strings and comments,
/// run before the parser; what it lets through is still the parser's to judge.
std::string nesting_failure(const std::string& text) {
  const std::size_t n = text.size();
  std::vector<char> open;  // '[' an array, '{' an inline table
  bool in_key = true;      // at a line's key or table name, or a key inside an inline table
  int key_parts = 1;
  std::size_t i = 0;
  while (i < n) {
    const char c = text[i];
    if (c == '#') {  // a comment, to the end of the line
      while (i < n && text[i] != '\n') ++i;
      continue;
    }
    if (c == '"' || c == '\'') {  // a string (or a quoted key): skipped whole
      const bool basic = c == '"';
      if (i + 2 < n && text[i + 1] == c && text[i + 2] == c) {
        std::size_t j = i + 3;
        while (j < n && !(text[j] == c && j + 2 < n && text[j + 1] == c && text[j + 2] == c))
          j += basic && text[j] == '\\' ? 2 : 1;
        j += 3;
        for (int extra = 0; extra < 2 && j < n && text[j] == c; ++extra) ++j;  // """a"""" ends with a quote
        i = j;
      } else {
        std::size_t j = i + 1;
        while (j < n && text[j] != c && text[j] != '\n') j += basic && text[j] == '\\' ? 2 : 1;
        i = j + 1;
      }
      continue;
    }
    if (c == '\n') {
      if (open.empty()) {
        in_key = true;
        key_parts = 1;
      }
      ++i;
      continue;
    }
    if (in_key) {
      if (c == '.' && ++key_parts > kMaxTomlKeyParts)
        return "a dotted key or table name of more than " + std::to_string(kMaxTomlKeyParts) + " parts at " +
               line_and_column(text, i);
      if (c == '=') {
        in_key = false;
        key_parts = 1;
      } else if (c == '}' && !open.empty()) {  // an empty inline table, or a trailing comma
        open.pop_back();
        in_key = false;
      } else if (c == '[' && !open.empty()) {  // not TOML, but counted as nesting all the same
        open.push_back('[');
      }
      ++i;
      continue;
    }
    if (c == '[' || c == '{') {
      open.push_back(c);
      if (open.size() > static_cast<std::size_t>(kMaxTomlNesting))
        return "arrays and inline tables nested more than " + std::to_string(kMaxTomlNesting) + " deep at " +
               line_and_column(text, i);
      if (c == '{') {
        in_key = true;
        key_parts = 1;
      }
    } else if ((c == ']' || c == '}') && !open.empty()) {
      open.pop_back();
    } else if (c == ',' && !open.empty() && open.back() == '{') {
      in_key = true;
      key_parts = 1;
    }
    ++i;
  }
  return {};
}

std::string python_string(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\\' || c == '\'') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out + "'";
}

std::string python_float(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buffer[64];
  int precision = 1;
  for (; precision <= 17; ++precision) {
    std::snprintf(buffer, sizeof buffer, "%.*g", precision, x);
    if (std::strtod(buffer, nullptr) == x) break;
  }
  std::string s = buffer;
  const std::size_t e = s.find('e');
  if (e != std::string::npos) {
    const int exponent = std::atoi(s.c_str() + e + 1);
    if (exponent >= -4 && exponent < 16) {  // Python writes these positionally
      std::snprintf(buffer, sizeof buffer, "%.*f", std::max(0, precision - 1 - exponent), x);
      s = buffer;
    }
  }
  if (s.find_first_of(".eninf") == std::string::npos) s += ".0";
  return s;
}


std::string text_failure(const std::string& text) {
  std::string failure = utf8_failure(text);
  return failure.empty() ? nesting_failure(text) : failure;
}
}  // namespace

std::string format_float(double value) { return python_float(value); }

std::string format_g(double value) {
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  if (std::isnan(value)) return "nan";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%g", value);
  return buffer;
}

std::string repr(const Node& value) {
  if (!value) return "None";
  if (is_bool(value)) return value->as<bool>()->get() ? "True" : "False";
  if (is_int(value)) return std::to_string(value->as<std::int64_t>()->get());
  if (is_float(value)) return python_float(value->as<double>()->get());
  if (value->is_value()) {
    if (auto s = value->as<std::string>()) return python_string(s->get());
    return "<date/time>";
  }
  if (value->is_array()) {
    std::string out = "[";
    const auto& items = value->as_array()->get();
    for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", " : "") + repr(items[i]);
    return out + "]";
  }
  if (value->is_table_array()) {
    std::string out = "[";
    const auto& items = value->as_table_array()->get();
    for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", " : "") + repr(items[i]);
    return out + "]";
  }
  if (value->is_table()) {
    std::string out = "{";
    bool first = true;
    for (const auto& item : *value->as_table()) {
      out += (first ? "" : ", ") + python_string(item.first) + ": " + repr(item.second);
      first = false;
    }
    return out + "}";
  }
  return "?";
}

void Reader::fail(const std::string& field, const std::string& reason) const {
  thrower_(file_, field, reason);
  std::abort();  // the thrower throws
}

Table Reader::parse(const std::string& text) const {
  const std::string failure = text_failure(text);
  if (!failure.empty()) fail("(syntax)", failure);
  std::istringstream stream(text);
  try {
    cpptoml::parser parser(stream);
    return parser.parse();
  } catch (const cpptoml::parse_exception& e) {
    fail("(syntax)", e.what());
  }
}

Table Reader::table(const Node& value, const std::string& path, const std::vector<std::string>& allowed) const {
  if (!value || !value->is_table()) fail(path.empty() ? "(file)" : path, "must be a table (got " + repr(value) + ")");
  Table t = value->as_table();
  for (const auto& item : *t) {
    bool known = false;
    for (const std::string& key : allowed) known = known || key == item.first;
    if (!known) {
      std::string list;
      for (std::size_t i = 0; i < allowed.size(); ++i) list += (i ? ", " : "") + allowed[i];
      fail(join(path, item.first), "unknown key (allowed here: " + list + ")");
    }
  }
  return t;
}

Table Reader::sub_table(const Table& t, const std::string& path, const std::string& key, bool required,
                        const std::vector<std::string>& allowed) const {
  const std::string sub = join(path, key);
  if (!t->contains(key)) {
    if (required) fail(sub, "missing table (required)");
    return nullptr;
  }
  return table(t->get(key), sub, allowed);
}

std::vector<Table> Reader::table_array(const Table& t, const std::string& path, const std::string& key) const {
  const std::string sub = join(path, key);
  std::vector<Table> out;
  if (!t->contains(key)) return out;
  const Node node = t->get(key);
  if (node->is_table_array()) {
    for (const auto& element : node->as_table_array()->get()) out.push_back(element);
    return out;
  }
  if (node->is_array() && node->as_array()->get().empty()) return out;
  fail(sub, "must be an array of tables ([[" + sub + "]])");
}

double Reader::number_node(const Node& node, const std::string& path, const Num& spec) const {
  double value = 0.0;
  if (spec.integer) {
    if (!is_int(node)) fail(path, "must be an integer (got " + repr(node) + ")");
    value = static_cast<double>(node->as<std::int64_t>()->get());
  } else {
    if (!is_number(node)) fail(path, "must be a number (got " + repr(node) + ")");
    value = node->as<double>()->get();
  }
  if (!std::isfinite(value)) fail(path, "must be finite (got " + repr(node) + ")");
  if (spec.has_min) {
    if (spec.min_exclusive && !(value > spec.min))
      fail(path, "must be > " + format_g(spec.min) + " (got " + format_g(value) + ")");
    if (!spec.min_exclusive && value < spec.min)
      fail(path, "must be >= " + format_g(spec.min) + " (got " + format_g(value) + ")");
  }
  if (spec.has_max && value > spec.max) fail(path, "must be <= " + format_g(spec.max) + " (got " + format_g(value) + ")");
  return value;
}

std::optional<double> Reader::number(const Table& t, const std::string& path, const std::string& key,
                                     const Num& spec) const {
  const std::string sub = join(path, key);
  if (!t->contains(key)) {
    if (spec.required) fail(sub, "missing (required)");
    if (!spec.has_fallback) return std::nullopt;
    return spec.fallback;
  }
  return number_node(t->get(key), sub, spec);
}

std::optional<std::string> Reader::string(const Table& t, const std::string& path, const std::string& key,
                                          bool required, const std::optional<std::string>& fallback,
                                          const std::vector<std::string>& choices) const {
  const std::string sub = join(path, key);
  if (!t->contains(key)) {
    if (required) fail(sub, "missing (required)");
    return fallback;
  }
  const Node node = t->get(key);
  const auto s = node->is_value() ? node->as<std::string>() : nullptr;
  if (!s) fail(sub, "must be a string (got " + repr(node) + ")");
  if (!choices.empty()) {
    bool ok = false;
    std::string list;
    for (std::size_t i = 0; i < choices.size(); ++i) {
      ok = ok || choices[i] == s->get();
      list += (i ? ", " : "") + python_string(choices[i]);
    }
    if (!ok) fail(sub, "must be one of " + list + " (got " + repr(node) + ")");
  }
  return s->get();
}

std::optional<bool> Reader::boolean(const Table& t, const std::string& path, const std::string& key, bool required,
                                    const std::optional<bool>& fallback) const {
  const std::string sub = join(path, key);
  if (!t->contains(key)) {
    if (required) fail(sub, "missing (required)");
    return fallback;
  }
  const Node node = t->get(key);
  const auto b = node->is_value() ? node->as<bool>() : nullptr;
  if (!b) fail(sub, "must be true or false (got " + repr(node) + ")");
  return b->get();
}

Eigen::Vector3d Reader::vector3_node(const Node& node, const std::string& path, const Num& item) const {
  if (!node->is_array() || node->as_array()->get().size() != 3)
    fail(path, "must be a list of 3 numbers (got " + repr(node) + ")");
  const auto& items = node->as_array()->get();
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v(i) = number_node(items[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]", item);
  return v;
}

std::optional<Eigen::Vector3d> Reader::vector3(const Table& t, const std::string& path, const std::string& key,
                                               bool required, const std::optional<Eigen::Vector3d>& fallback,
                                               const Num& item) const {
  const std::string sub = join(path, key);
  if (!t->contains(key)) {
    if (required) fail(sub, "missing (required)");
    return fallback;
  }
  return vector3_node(t->get(key), sub, item);
}

Eigen::Matrix3d Reader::matrix3(const Node& node, const std::string& path, const Num& diagonal_item, bool symmetric,
                                bool nonnegative_diagonal, const std::string& shape_message, bool* was_diagonal) const {
  const bool list3 = node->is_array() && node->as_array()->get().size() == 3;
  if (list3) {
    const auto& items = node->as_array()->get();
    bool all_lists = true, no_lists = true;
    for (const Node& item : items) {
      all_lists = all_lists && item->is_array();
      no_lists = no_lists && !item->is_array();
    }
    if (no_lists) {
      if (was_diagonal) *was_diagonal = true;
      return vector3_node(node, path, diagonal_item).asDiagonal();
    }
    if (all_lists) {
      if (was_diagonal) *was_diagonal = false;
      Eigen::Matrix3d m;
      for (int i = 0; i < 3; ++i)
        m.row(i) = vector3_node(items[static_cast<std::size_t>(i)], path + "[" + std::to_string(i) + "]", Num::req())
                       .transpose();
      if (symmetric) {
        for (int i = 0; i < 3; ++i)
          for (int j = i + 1; j < 3; ++j)
            if (std::abs(m(i, j) - m(j, i)) > 1e-9 * std::max(1.0, std::abs(m(i, j))))
              fail(path, "a 3x3 stiffness must be symmetric");
      }
      if (nonnegative_diagonal) {
        for (int i = 0; i < 3; ++i)
          if (m(i, i) < 0.0)
            fail(path + "[" + std::to_string(i) + "][" + std::to_string(i) + "]",
                 "must be >= 0 (got " + format_g(m(i, i)) + ")");
      }
      return m;
    }
  }
  fail(path, shape_message + " (got " + repr(node) + ")");
}

std::string read_text_file(const std::string& path, Thrower thrower, const char* what) {
  std::string text;
  int error_number = 0;
  const std::string failure = read_bounded_file(path, what, text, kMaxConfigFileBytes, &error_number);
  if (error_number == ENOENT) thrower(printable_path(path), "(file)", "not found");
  if (!failure.empty()) thrower(printable_path(path), "(file)", failure);
  return text;
}

}  // namespace toml_schema

void check_toml_text(const std::string& text, const std::string& source) {
  const std::string failure = toml_schema::text_failure(text);
  if (!failure.empty()) throw ConfigFileError(source, "(syntax)", failure);
}

std::string read_toml_file(const std::string& path, const std::string& what) {
  const toml_schema::Thrower thrower = [](const std::string& file, const std::string& field,
                                         const std::string& reason) { throw ConfigFileError(file, field, reason); };
  const std::string text = toml_schema::read_text_file(path, thrower, what.c_str());
  check_toml_text(text, path);
  return text;
}

}  // namespace freewrist
