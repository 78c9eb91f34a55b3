// Reading a configuration file whole, with bounds: a regular file, at most
// max_bytes, a path without NUL bytes. What a loader is given may be a
// directory, /dev/zero, a FIFO, a huge file or a path with a NUL in it (from
// Python); each is a ConfigError naming the file, never a crash, a hang, an
// out-of-memory abort or another file read in its place.
#pragma once

#include <sys/stat.h>

#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <string>

#include "freewrist/config_error.hpp"

namespace freewrist {

/// Configuration files are small: 1 MiB is far above any real one.
inline constexpr std::size_t kMaxConfigFileBytes = std::size_t{1} << 20;

/// The path as it can be printed: control bytes and NUL as \xNN.
inline std::string printable_path(const std::string& path) {
  std::string out;
  for (const char c : path) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", u);
      out += b;
    } else {
      out += c;
    }
  }
  return out;
}

/// Reads the file at path whole into text, within the bounds. Returns why it
/// could not (e.g. "is a directory, not a gains file"; `what` names what the
/// file was to be), or an empty string when text holds the file. error_number
/// is the errno of a failed open (ENOENT: no such file), else 0.
inline std::string read_bounded_file(const std::string& path, const char* what, std::string& text,
                                     std::size_t max_bytes = kMaxConfigFileBytes, int* error_number = nullptr) {
  text.clear();
  if (error_number) *error_number = 0;
  if (path.empty()) return "the path is empty";
  if (path.find('\0') != std::string::npos) return std::string("the path contains a NUL byte (") + what + ")";
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    const int e = errno;
    if (error_number) *error_number = e;
    return std::string("cannot open the ") + what + ": " + std::strerror(e);
  }
  if (S_ISDIR(info.st_mode)) return std::string("is a directory, not a ") + what;
  if (!S_ISREG(info.st_mode)) return std::string("not a regular file (a device, FIFO or socket), not a ") + what;
  const std::string too_large =
      std::string("too large for a ") + what + " (at most " + std::to_string(max_bytes) + " bytes)";
  if (static_cast<unsigned long long>(info.st_size) > max_bytes) return too_large;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    const int e = errno;
    if (error_number) *error_number = e;
    return std::string("cannot open the ") + what + ": " + std::strerror(e);
  }
  char buffer[65536];
  std::size_t n = 0;
  // Bounded even if the file grows while it is read.
  while ((n = std::fread(buffer, 1, sizeof buffer, f)) > 0) {
    text.append(buffer, n);
    if (text.size() > max_bytes) {
      std::fclose(f);
      text.clear();
      return too_large;
    }
  }
  const bool failed = std::ferror(f) != 0;
  const int e = errno;
  std::fclose(f);
  if (failed) {
    text.clear();
    return std::string("reading the ") + what + " failed: " + std::strerror(e);
  }
  return {};
}

/// The whole text of the file at path; ConfigError "<path>: <why>" (naming
/// `what` it was to be) when it is not a readable regular file of at most max_bytes.
inline std::string read_config_file(const std::string& path, const char* what,
                                    std::size_t max_bytes = kMaxConfigFileBytes) {
  std::string text;
  const std::string failure = read_bounded_file(path, what, text, max_bytes);
  if (!failure.empty()) throw ConfigError((path.empty() ? std::string(what) : printable_path(path)) + ": " + failure);
  return text;
}

}  // namespace freewrist
