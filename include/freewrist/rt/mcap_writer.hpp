// A small, exact MCAP writer (https://mcap.dev/spec, major version 0): the
// records freewrist-rt's log needs and nothing else.
//
// Why it exists: Debian 12 packages no C++ MCAP library, and the real-time
// runner must not depend on Python. Python writes MCAP with PyPI `mcap`
// (python/freewrist/logs.py); this writer is tested by reading its files
// back with that library and against the spec's record layout
// (tests/cpp/test_mcap_writer.cpp, tests/python/test_logs.py).
//
// The file is unchunked (no compression, no message indexes): magic, Header,
// the data section (Schema, Channel and Message records in the order they are
// written), DataEnd, a summary section (every Schema and Channel again, one
// Statistics record), its Summary Offset records, Footer, magic. Integers are
// little-endian; strings and byte arrays carry a uint32 length prefix.
//
// Not for the real-time thread: it writes through stdio and may allocate. In
// freewrist-rt it runs on the log writer's thread (rt/rt_log.hpp).
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

namespace freewrist {

class McapWriter {
 public:
  /// Creates path and writes the magic and the Header record (profile "" or
  /// e.g. "ros2"). ConfigError naming the path when it cannot be opened.
  explicit McapWriter(const std::string& path, const std::string& profile = "",
                      const std::string& library = "freewrist");
  /// Closes the file (close()) if still open.
  ~McapWriter();
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  /// A schema (encoding e.g. "jsonschema"); returns its id (1, 2, ...).
  std::uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  /// A channel on a topic (message_encoding e.g. "json"); returns its id (0, 1, ...).
  std::uint16_t add_channel(std::uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  /// One message; log_time and publish_time in nanoseconds. Its sequence is
  /// the channel's message count.
  void write_message(std::uint16_t channel_id, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                     const char* data, std::size_t size);
  void write_message(std::uint16_t channel_id, std::uint64_t log_time_ns, const std::string& data) {
    write_message(channel_id, log_time_ns, log_time_ns, data.data(), data.size());
  }

  /// Writes DataEnd, the summary section and the footer, and closes the file.
  /// Returns false if any write failed (disk full, ...).
  bool close();
  /// No write has failed so far.
  bool ok() const noexcept { return ok_; }
  std::uint64_t message_count() const noexcept { return message_count_; }
  const std::string& path() const noexcept { return path_; }

 private:
  struct Schema {
    std::uint16_t id;
    std::string name, encoding, data;
  };
  struct Channel {
    std::uint16_t id, schema_id;
    std::string topic, message_encoding;
    std::map<std::string, std::string> metadata;
    std::uint64_t messages = 0;
  };
  void write_record(std::uint8_t opcode, const std::string& content);
  void write_raw(const void* data, std::size_t size);
  static std::string schema_record(const Schema& s);
  static std::string channel_record(const Channel& c);

  std::string path_;
  std::FILE* file_ = nullptr;
  bool ok_ = true;
  std::uint64_t offset_ = 0;  // bytes written so far
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::uint64_t message_count_ = 0;
  std::uint64_t first_time_ns_ = 0, last_time_ns_ = 0;
  std::string message_buffer_;  // reused for each message record
};

}  // namespace freewrist
