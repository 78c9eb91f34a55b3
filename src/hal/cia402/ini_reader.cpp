#include "freewrist/hal/cia402/ini_reader.hpp"

#include "freewrist/bounded_read.hpp"

#include <cctype>
#include <fstream>
#include <set>
#include <sstream>

namespace freewrist {
namespace {

std::string trim(const std::string& s) {
  const std::size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return std::string();
  const std::size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

bool iequals(const std::string& a, const std::string& b) { return a.size() == b.size() && lower(a) == lower(b); }

const IniEntry* IniSection::find(const std::string& key) const {
  for (const IniEntry& e : entries)
    if (case_insensitive ? iequals(e.key, key) : e.key == key) return &e;
  return nullptr;
}

const IniSection* IniDocument::find(const std::string& name) const {
  for (const IniSection& s : sections)
    if (s.case_insensitive ? iequals(s.name, name) : s.name == name) return &s;
  return nullptr;
}

std::string IniDocument::where(int line) const {
  return line > 0 ? source + ":" + std::to_string(line) + ": " : source + ": ";
}

IniDocument parse_ini(const std::string& text, const std::string& source, const IniSyntax& syntax) {
  IniDocument doc;
  doc.source = source;
  std::istringstream in(text);
  std::string raw;
  int line_number = 0;
  std::set<std::string> section_names;
  std::set<std::string> keys;
  const auto fold = [&](const std::string& s) { return syntax.case_insensitive ? lower(s) : s; };
  const auto fail = [&](const std::string& reason) {
    throw ConfigError(source + ":" + std::to_string(line_number) + ": " + reason);
  };
  while (std::getline(in, raw)) {
    ++line_number;
    std::string line = raw;
    if (syntax.inline_comments) {
      const std::size_t comment = line.find_first_of("#;");
      if (comment != std::string::npos) line = line.substr(0, comment);
    }
    line = trim(line);
    if (line.empty() || (!syntax.inline_comments && line.front() == ';')) continue;
    if (line.front() == '[') {
      if (line.back() != ']') fail("a section header must end with ']' (got '" + line + "')");
      IniSection section;
      section.name = trim(line.substr(1, line.size() - 2));
      section.line = line_number;
      section.case_insensitive = syntax.case_insensitive;
      if (!section_names.insert(fold(section.name)).second) fail("[" + section.name + "]: section given twice");
      keys.clear();
      doc.sections.push_back(std::move(section));
      continue;
    }
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) fail("expected 'key = value' (got '" + line + "')");
    IniEntry entry{trim(line.substr(0, eq)), trim(line.substr(eq + 1)), line_number};
    if (doc.sections.empty()) fail(entry.key + ": key outside any [section]");
    IniSection& section = doc.sections.back();
    if (!keys.insert(fold(entry.key)).second) fail("[" + section.name + "] " + entry.key + ": given twice");
    section.entries.push_back(std::move(entry));
  }
  return doc;
}

IniDocument read_ini_file(const std::string& path, const IniSyntax& syntax) {
  return parse_ini(read_config_file(path, "INI file"), printable_path(path), syntax);
}

}  // namespace freewrist
