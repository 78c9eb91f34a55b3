#include "toml_schema.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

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

std::string read_text_file(const std::string& path, Thrower thrower) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int error = errno;
    if (error == ENOENT) thrower(path, "(file)", "not found");
    thrower(path, "(file)", std::string("cannot be read: ") + std::strerror(error));
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) thrower(path, "(file)", "cannot be read");
  return text.str();
}

}  // namespace toml_schema
}  // namespace freewrist
