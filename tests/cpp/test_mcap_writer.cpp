// The MCAP writer against the spec's record layout (https://mcap.dev/spec):
// a minimal reader here walks the file record by record and checks every
// field it wrote. The round trip through PyPI's mcap reader (and Foxglove's
// schemas in the messages) is tests/python/test_logs.py.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "freewrist/config_error.hpp"
#include "freewrist/rt/mcap_writer.hpp"
#include "freewrist/rt/rt_mcap.hpp"

namespace freewrist {
namespace {

struct Cursor {
  const std::string& bytes;
  std::size_t at = 0;
  template <class T>
  T get() {
    EXPECT_LE(at + sizeof(T), bytes.size());
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[at + i])) << (8 * i);
    at += sizeof(T);
    return static_cast<T>(v);
  }
  std::string str() {
    const auto n = get<std::uint32_t>();
    std::string s = bytes.substr(at, n);
    at += n;
    return s;
  }
};

struct Record {
  std::uint8_t opcode;
  std::size_t offset;  // of the opcode
  std::string content;
};

const std::string kMagic("\x89MCAP0\r\n", 8);

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<Record> records(const std::string& file) {
  EXPECT_EQ(file.substr(0, 8), kMagic);
  EXPECT_EQ(file.substr(file.size() - 8), kMagic);
  std::vector<Record> out;
  Cursor c{file, 8};
  while (c.at < file.size() - 8) {
    Record r;
    r.offset = c.at;
    r.opcode = c.get<std::uint8_t>();
    const auto length = c.get<std::uint64_t>();
    EXPECT_LE(c.at + length, file.size() - 8) << "record at " << r.offset << " runs past the end";
    r.content = file.substr(c.at, length);
    c.at += length;
    out.push_back(r);
  }
  EXPECT_EQ(c.at, file.size() - 8);  // the records tile the file exactly
  return out;
}

TEST(McapWriter, EveryRecordFollowsTheSpecsLayout) {
  const std::string path = ::testing::TempDir() + "/layout.mcap";
  {
    McapWriter w(path, "ros2", "freewrist-test");
    const auto s1 = w.add_schema("a.Schema", "jsonschema", "{\"type\":\"object\"}");
    const auto s2 = w.add_schema("b.Schema", "jsonschema", "{}");
    EXPECT_EQ(s1, 1);
    EXPECT_EQ(s2, 2);
    const auto c0 = w.add_channel(s1, "/one", "json", {{"k", "v"}, {"a", "b"}});
    const auto c1 = w.add_channel(s2, "/two", "json");
    EXPECT_EQ(c0, 0);
    EXPECT_EQ(c1, 1);
    w.write_message(c0, 1000, "{\"x\":1}");
    w.write_message(c1, 500, "{}");
    w.write_message(c0, 3000, 2000, "[1,2]", 5);
    EXPECT_EQ(w.message_count(), 3u);
    EXPECT_THROW(w.add_channel(7, "/bad", "json"), ConfigError);
    EXPECT_TRUE(w.close());
  }
  const std::string file = read_file(path);
  const std::vector<Record> rs = records(file);
  ASSERT_GE(rs.size(), 12u);
  // Header first: profile and library.
  ASSERT_EQ(rs[0].opcode, 0x01);
  {
    Cursor c{rs[0].content};
    EXPECT_EQ(c.str(), "ros2");
    EXPECT_EQ(c.str(), "freewrist-test");
  }
  // Schema 1, Schema 2, Channel 0 (with its metadata map), Channel 1, 3 messages, DataEnd.
  ASSERT_EQ(rs[1].opcode, 0x03);
  {
    Cursor c{rs[1].content};
    EXPECT_EQ(c.get<std::uint16_t>(), 1);
    EXPECT_EQ(c.str(), "a.Schema");
    EXPECT_EQ(c.str(), "jsonschema");
    EXPECT_EQ(c.str(), "{\"type\":\"object\"}");
    EXPECT_EQ(c.at, rs[1].content.size());
  }
  ASSERT_EQ(rs[3].opcode, 0x04);
  {
    Cursor c{rs[3].content};
    EXPECT_EQ(c.get<std::uint16_t>(), 0);
    EXPECT_EQ(c.get<std::uint16_t>(), 1);
    EXPECT_EQ(c.str(), "/one");
    EXPECT_EQ(c.str(), "json");
    const auto map_bytes = c.get<std::uint32_t>();
    EXPECT_EQ(map_bytes, 4u * 4 + 4);  // two entries of two 1-byte strings
    std::map<std::string, std::string> metadata;
    const std::size_t end = c.at + map_bytes;
    while (c.at < end) {
      const std::string k = c.str();
      metadata[k] = c.str();
    }
    EXPECT_EQ(metadata, (std::map<std::string, std::string>{{"a", "b"}, {"k", "v"}}));
    EXPECT_EQ(c.at, rs[3].content.size());
  }
  const std::vector<std::tuple<int, int, std::uint64_t, std::uint64_t, std::string>> expected = {
      {0, 0, 1000, 1000, "{\"x\":1}"}, {1, 0, 500, 500, "{}"}, {0, 1, 3000, 2000, "[1,2]"}};
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const Record& r = rs[5 + i];
    ASSERT_EQ(r.opcode, 0x05);
    Cursor c{r.content};
    EXPECT_EQ(c.get<std::uint16_t>(), std::get<0>(expected[i]));
    EXPECT_EQ(c.get<std::uint32_t>(), static_cast<std::uint32_t>(std::get<1>(expected[i])));  // per-channel sequence
    EXPECT_EQ(c.get<std::uint64_t>(), std::get<2>(expected[i]));
    EXPECT_EQ(c.get<std::uint64_t>(), std::get<3>(expected[i]));
    EXPECT_EQ(r.content.substr(c.at), std::get<4>(expected[i]));
  }
  ASSERT_EQ(rs[8].opcode, 0x0F);  // DataEnd
  EXPECT_EQ(rs[8].content.size(), 4u);

  // Footer last: its offsets locate the summary (schemas, channels, statistics) and the summary offsets.
  const Record& footer = rs.back();
  ASSERT_EQ(footer.opcode, 0x02);
  Cursor f{footer.content};
  const auto summary_start = f.get<std::uint64_t>();
  const auto summary_offset_start = f.get<std::uint64_t>();
  EXPECT_EQ(f.get<std::uint32_t>(), 0u);
  EXPECT_EQ(summary_start, rs[9].offset);
  std::map<int, std::pair<std::uint64_t, std::uint64_t>> groups;
  std::size_t i = 9;
  int schemas = 0, channels = 0;
  for (; rs[i].offset < summary_offset_start; ++i) {
    if (rs[i].opcode == 0x03) ++schemas;
    if (rs[i].opcode == 0x04) ++channels;
    if (rs[i].opcode == 0x0B) {
      Cursor c{rs[i].content};
      EXPECT_EQ(c.get<std::uint64_t>(), 3u);  // messages
      EXPECT_EQ(c.get<std::uint16_t>(), 2);   // schemas
      EXPECT_EQ(c.get<std::uint32_t>(), 2u);  // channels
      EXPECT_EQ(c.get<std::uint32_t>(), 0u);  // attachments
      EXPECT_EQ(c.get<std::uint32_t>(), 0u);  // metadata
      EXPECT_EQ(c.get<std::uint32_t>(), 0u);  // chunks
      EXPECT_EQ(c.get<std::uint64_t>(), 500u);   // first message time
      EXPECT_EQ(c.get<std::uint64_t>(), 3000u);  // last
      EXPECT_EQ(c.get<std::uint32_t>(), 2u * (2 + 8));
      EXPECT_EQ(c.get<std::uint16_t>(), 0);
      EXPECT_EQ(c.get<std::uint64_t>(), 2u);
      EXPECT_EQ(c.get<std::uint16_t>(), 1);
      EXPECT_EQ(c.get<std::uint64_t>(), 1u);
    }
  }
  EXPECT_EQ(schemas, 2);
  EXPECT_EQ(channels, 2);
  EXPECT_EQ(rs[i].offset, summary_offset_start);
  for (; rs[i].opcode == 0x0E; ++i) {
    Cursor c{rs[i].content};
    const auto opcode = c.get<std::uint8_t>();
    const auto start = c.get<std::uint64_t>();
    const auto length = c.get<std::uint64_t>();
    groups[opcode] = {start, length};
  }
  EXPECT_EQ(&rs[i], &rs.back());
  ASSERT_EQ(groups.size(), 3u);
  // Each summary offset covers exactly its group's records.
  for (const auto& [opcode, range] : groups) {
    std::uint64_t covered = 0;
    for (const Record& r : rs)
      if (r.offset >= range.first && r.offset < range.first + range.second) {
        EXPECT_EQ(r.opcode, opcode);
        covered += 1 + 8 + r.content.size();
      }
    EXPECT_EQ(covered, range.second) << "group " << opcode;
  }
}

TEST(McapWriter, AnUnwritablePathIsAConfigErrorNamingIt) {
  try {
    McapWriter w("/nonexistent-folder/x.mcap");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-folder/x.mcap"), std::string::npos);
  }
}

TEST(RtMcap, EverySchemaNamesItsTopicsType) {
  ASSERT_EQ(mcap_schemas().size(), mcap_topics().size());
  EXPECT_EQ(mcap_schemas()[2].name, "foxglove.FrameTransforms");
  EXPECT_EQ(mcap_schemas()[3].name, "foxglove.SceneUpdate");
  EXPECT_EQ(mcap_schemas()[4].name, "foxglove.Log");
  for (const McapSchemaDefinition& s : mcap_schemas()) {
    EXPECT_EQ(s.json_schema.find('$'), std::string::npos) << s.name;  // every placeholder expanded
    EXPECT_NE(s.json_schema.find("\"title\":\"" + s.name + "\""), std::string::npos);
  }
}

TEST(RtMcap, InstantaneousCentreIsTheLeverArmsPivot) {
  // J = diag(j, 1, j): the pivot at s = L / (1 - j) along the probe.
  const double L = 0.25, j = -0.25;
  const Eigen::Vector3d W(0.1, 0.2, 0.3), u(1.0, 0.0, 0.0);
  const Eigen::Vector3d c = instantaneous_centre(Eigen::Vector3d(j, 1.0, j).asDiagonal(), W, 2.0 * u, L);
  EXPECT_LT((c - (W + L / (1.0 - j) * u)).norm(), 1e-15);
  EXPECT_FALSE(instantaneous_centre(Eigen::Matrix3d::Identity(), W, u, L).allFinite());  // no finite centre
}

}  // namespace
}  // namespace freewrist
