#pragma once
// Internal: the numeric CSV reader and number formatting shared by glide's CSV formats.
// Hand-written: the formats are plain `name,name,...` headers over finite decimal numbers,
// and the checks glide needs (line numbers, exact headers, NaN rejection) are the point.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace glide::internal {

/// A numeric CSV file: the header's column names and the values, row-major.
struct CsvTable {
  std::vector<std::string> columns;
  std::vector<double> values;  // rows * columns.size()
  std::size_t rows = 0;

  [[nodiscard]] double at(std::size_t row, std::size_t column) const { return values[row * columns.size() + column]; }
  /// Index of `name` among the columns, or -1.
  [[nodiscard]] int Find(std::string_view name) const;
};

/// Reads a CSV with a header line and finite numbers in every field. Blank lines are
/// skipped. @throws InputError naming the file (and line) on a missing file, an empty file,
/// a header without every one of `required` (or, when `exact`, not exactly `required`),
/// a row with the wrong number of fields, or a field that is not a finite number.
CsvTable ReadNumericCsv(const std::filesystem::path& path, const std::vector<std::string>& required, bool exact);

/// Shortest text that reads back as exactly `value` (fmt's round-trip formatting).
std::string FormatNumber(double value);

}  // namespace glide::internal
