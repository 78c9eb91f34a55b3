// An enum's values with their names (and a line that says what each means),
// in one table beside the enum: to_string() and the Python bindings both read
// it, so a new value is added in one place.
#pragma once

#include <cstddef>

namespace freewrist {

template <class Enum>
struct NamedValue {
  Enum value;
  const char* name;         // lower_snake_case; Python spells it in upper case
  const char* description;  // what it means, one line
};

/// The name of `value` in `table`, or "unknown".
template <class Enum, std::size_t N>
constexpr const char* name_in(const NamedValue<Enum> (&table)[N], Enum value) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    if (table[i].value == value) return table[i].name;
  return "unknown";
}

/// True when the table lists 0, 1, ..., N-1 in order (checked by static_assert
/// beside each table: no value forgotten, none twice).
template <class Enum, std::size_t N>
constexpr bool lists_every_value_in_order(const NamedValue<Enum> (&table)[N]) noexcept {
  for (std::size_t i = 0; i < N; ++i)
    if (static_cast<std::size_t>(table[i].value) != i) return false;
  return true;
}

}  // namespace freewrist
