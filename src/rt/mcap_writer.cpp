#include "freewrist/rt/mcap_writer.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "freewrist/config_error.hpp"

namespace freewrist {
namespace {

constexpr unsigned char kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Opcode : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian appends (the spec's integer encoding), whatever the host.
template <class T>
void put(std::string& out, T value) {
  for (std::size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<char>((static_cast<std::uint64_t>(value) >> (8 * i)) & 0xFF));
}

void put_string(std::string& out, const std::string& s) {
  put<std::uint32_t>(out, static_cast<std::uint32_t>(s.size()));
  out += s;
}

void put_string_map(std::string& out, const std::map<std::string, std::string>& map) {
  std::string entries;
  for (const auto& [key, value] : map) {
    put_string(entries, key);
    put_string(entries, value);
  }
  put<std::uint32_t>(out, static_cast<std::uint32_t>(entries.size()));
  out += entries;
}

}  // namespace

McapWriter::McapWriter(const std::string& path, const std::string& profile, const std::string& library) : path_(path) {
  file_ = std::fopen(path_.c_str(), "wb");
  if (!file_) throw ConfigError("mcap log: cannot open '" + path_ + "' for writing: " + std::strerror(errno));
  write_raw(kMagic, sizeof kMagic);
  std::string header;
  put_string(header, profile);
  put_string(header, library);
  write_record(kHeader, header);
}

McapWriter::~McapWriter() {
  if (file_) close();
}

void McapWriter::write_raw(const void* data, std::size_t size) {
  if (!file_) return;
  if (std::fwrite(data, 1, size, file_) != size) ok_ = false;
  offset_ += size;
}

void McapWriter::write_record(std::uint8_t opcode, const std::string& content) {
  std::string head;
  head.push_back(static_cast<char>(opcode));
  put<std::uint64_t>(head, content.size());
  write_raw(head.data(), head.size());
  write_raw(content.data(), content.size());
}

std::string McapWriter::schema_record(const Schema& s) {
  std::string r;
  put<std::uint16_t>(r, s.id);
  put_string(r, s.name);
  put_string(r, s.encoding);
  put_string(r, s.data);  // bytes: a uint32 length and the data, as a string
  return r;
}

std::string McapWriter::channel_record(const Channel& c) {
  std::string r;
  put<std::uint16_t>(r, c.id);
  put<std::uint16_t>(r, c.schema_id);
  put_string(r, c.topic);
  put_string(r, c.message_encoding);
  put_string_map(r, c.metadata);
  return r;
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& encoding, const std::string& data) {
  // Schema id 0 means "no schema": ids start at 1.
  const Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), name, encoding, data};
  schemas_.push_back(s);
  write_record(kSchema, schema_record(s));
  return s.id;
}

std::uint16_t McapWriter::add_channel(std::uint16_t schema_id, const std::string& topic,
                                      const std::string& message_encoding,
                                      const std::map<std::string, std::string>& metadata) {
  if (schema_id > schemas_.size()) throw ConfigError("mcap log: channel '" + topic + "': unknown schema id");
  Channel c{static_cast<std::uint16_t>(channels_.size()), schema_id, topic, message_encoding, metadata, 0};
  channels_.push_back(c);
  write_record(kChannel, channel_record(c));
  return c.id;
}

void McapWriter::write_message(std::uint16_t channel_id, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                               const char* data, std::size_t size) {
  if (!file_ || channel_id >= channels_.size()) {
    ok_ = false;
    return;
  }
  Channel& channel = channels_[channel_id];
  std::string& r = message_buffer_;
  r.clear();
  r.push_back(static_cast<char>(kMessage));
  put<std::uint64_t>(r, 2 + 4 + 8 + 8 + size);
  put<std::uint16_t>(r, channel_id);
  put<std::uint32_t>(r, static_cast<std::uint32_t>(channel.messages));
  put<std::uint64_t>(r, log_time_ns);
  put<std::uint64_t>(r, publish_time_ns);
  r.append(data, size);  // the rest of the record: no length prefix
  write_raw(r.data(), r.size());
  ++channel.messages;
  if (message_count_ == 0 || log_time_ns < first_time_ns_) first_time_ns_ = log_time_ns;
  last_time_ns_ = std::max(last_time_ns_, log_time_ns);
  ++message_count_;
}

bool McapWriter::close() {
  if (!file_) return ok_;
  std::string data_end;
  put<std::uint32_t>(data_end, 0);  // no data section CRC
  write_record(kDataEnd, data_end);

  // The summary: one group per record kind, each located by a Summary Offset.
  struct Group {
    std::uint8_t opcode;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  const std::uint64_t summary_start = offset_;
  if (!schemas_.empty()) {
    const std::uint64_t start = offset_;
    for (const Schema& s : schemas_) write_record(kSchema, schema_record(s));
    groups.push_back({kSchema, start, offset_ - start});
  }
  if (!channels_.empty()) {
    const std::uint64_t start = offset_;
    for (const Channel& c : channels_) write_record(kChannel, channel_record(c));
    groups.push_back({kChannel, start, offset_ - start});
  }
  {
    const std::uint64_t start = offset_;
    std::string stats;
    put<std::uint64_t>(stats, message_count_);
    put<std::uint16_t>(stats, static_cast<std::uint16_t>(schemas_.size()));
    put<std::uint32_t>(stats, static_cast<std::uint32_t>(channels_.size()));
    put<std::uint32_t>(stats, 0);  // attachments
    put<std::uint32_t>(stats, 0);  // metadata
    put<std::uint32_t>(stats, 0);  // chunks
    put<std::uint64_t>(stats, message_count_ ? first_time_ns_ : 0);
    put<std::uint64_t>(stats, message_count_ ? last_time_ns_ : 0);
    std::string counts;  // map<uint16 channel id, uint64 count>
    for (const Channel& c : channels_) {
      put<std::uint16_t>(counts, c.id);
      put<std::uint64_t>(counts, c.messages);
    }
    put<std::uint32_t>(stats, static_cast<std::uint32_t>(counts.size()));
    stats += counts;
    write_record(kStatistics, stats);
    groups.push_back({kStatistics, start, offset_ - start});
  }
  const std::uint64_t summary_offset_start = offset_;
  for (const Group& g : groups) {
    std::string r;
    put<std::uint8_t>(r, g.opcode);
    put<std::uint64_t>(r, g.start);
    put<std::uint64_t>(r, g.length);
    write_record(kSummaryOffset, r);
  }
  std::string footer;
  put<std::uint64_t>(footer, summary_start);
  put<std::uint64_t>(footer, summary_offset_start);
  put<std::uint32_t>(footer, 0);  // no summary CRC
  write_record(kFooter, footer);
  write_raw(kMagic, sizeof kMagic);
  if (std::fclose(file_) != 0) ok_ = false;
  file_ = nullptr;
  return ok_;
}

}  // namespace freewrist
