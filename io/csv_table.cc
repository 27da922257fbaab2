#include "io/csv_table.h"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <fstream>

#include "io/error.h"

namespace glide::internal {
namespace {

std::string_view Trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) text.remove_suffix(1);
  return text;
}

std::vector<std::string_view> SplitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(Trim(line.substr(start)));
      return fields;
    }
    fields.push_back(Trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& name : names) {
    if (!out.empty()) out += ',';
    out += name;
  }
  return out;
}

}  // namespace

int CsvTable::Find(std::string_view name) const {
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return static_cast<int>(i);
  }
  return -1;
}

CsvTable ReadNumericCsv(const std::filesystem::path& path, const std::vector<std::string>& required, bool exact) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
  CsvTable table;
  std::string line;
  std::size_t line_number = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_number;
    std::string_view text = Trim(line);
    if (line_number == 1 && text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);  // BOM
    if (text.empty()) continue;
    if (!have_header) {
      for (auto field : SplitFields(text)) table.columns.emplace_back(field);
      have_header = true;
      if (exact && table.columns != required) {
        throw InputError(fmt::format("{}: line {}: header is '{}', expected exactly '{}'", path.string(), line_number,
                                     std::string(text), Join(required)));
      }
      for (const auto& name : required) {
        if (table.Find(name) < 0) {
          throw InputError(fmt::format("{}: line {}: header '{}' lacks column '{}' (expected columns {})",
                                       path.string(), line_number, std::string(text), name, Join(required)));
        }
      }
      continue;
    }
    const auto fields = SplitFields(text);
    if (fields.size() != table.columns.size()) {
      throw InputError(fmt::format("{}: line {}: {} fields, expected {} ({})", path.string(), line_number,
                                   fields.size(), table.columns.size(), Join(table.columns)));
    }
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const std::string_view field = fields[i];
      double value = 0.0;
      const char* begin = field.data();
      const char* end = field.data() + field.size();
      if (begin != end && *begin == '+') ++begin;
      const auto result = std::from_chars(begin, end, value);
      if (field.empty() || result.ec != std::errc() || result.ptr != end) {
        throw InputError(fmt::format("{}: line {}: column '{}' is '{}', expected a number", path.string(), line_number,
                                     table.columns[i], std::string(field)));
      }
      if (!std::isfinite(value)) {
        throw InputError(fmt::format("{}: line {}: column '{}' is '{}', expected a finite number", path.string(),
                                     line_number, table.columns[i], std::string(field)));
      }
      table.values.push_back(value);
    }
    ++table.rows;
  }
  if (in.bad()) throw InputError(fmt::format("{}: read error", path.string()));
  if (!have_header) {
    throw InputError(fmt::format("{}: file is empty, expected a header '{}'", path.string(), Join(required)));
  }
  return table;
}

std::string FormatNumber(double value) { return fmt::format("{}", value); }

}  // namespace glide::internal
