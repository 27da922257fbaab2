// PCD clouds (docs/formats.md): binary written; ascii, binary and binary_compressed read
// through PCL's PCDReader (binary, binary_compressed) after glide's own header check;
// ascii bodies are parsed here.
//
// PCL's readHeader() resizes the point buffer to WIDTH * HEIGHT * point size before it
// looks at the data, so a hostile header would make it allocate gigabytes: the header
// is parsed and its counts are checked against the file's size here first.

#include <fmt/format.h>
#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "io/cloud_internal.h"
#include "io/error.h"

namespace glide::internal {
namespace {

// LZF's best case is a 3-byte back-reference that expands to 264 bytes.
constexpr double kMaxLzfExpansion = 90.0;
constexpr std::size_t kMaxHeaderBytes = 1 << 16;

struct PcdHeader {
  std::vector<std::string> fields;
  std::vector<std::size_t> sizes;
  std::vector<char> types;
  std::vector<std::size_t> counts;
  std::uint64_t width = 0, height = 0, points = 0;
  bool have_points = false;
  std::string data;
  std::size_t body = 0;  // offset of the data
};

PcdHeader ParsePcdHeader(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw InputError(fmt::format("{}: file not found", path.string()));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
  PcdHeader h;
  std::string line;
  std::size_t line_number = 0;
  const auto fail = [&](const std::string& what) {
    return InputError(fmt::format("{}: PCD header line {}: {}", path.string(), line_number, what));
  };
  const auto parse_count = [&](std::istringstream& words, const char* key) {
    std::string text;
    words >> text;
    std::uint64_t value = 0;
    const auto r = std::from_chars(text.data(), text.data() + text.size(), value);
    if (text.empty() || r.ec != std::errc() || r.ptr != text.data() + text.size()) {
      throw fail(fmt::format("{} '{}' is not a count", key, text));
    }
    return value;
  };
  std::vector<std::string> seen_keys;
  while (std::getline(in, line)) {
    ++line_number;
    const std::streamoff offset = in.tellg();
    if (offset > static_cast<std::streamoff>(kMaxHeaderBytes)) throw fail("header too long (not a PCD file?)");
    if (line.empty()) continue;
    if (line.back() == '\r') line.pop_back();
    if (!line.empty() && line[0] == '#') continue;
    // PCL re-reads this header with its own tokenizer (split on space, tab and CR) and acts on
    // every keyword line as it comes (each POINTS line resizes its buffer). So that both read
    // the same header, a line here is printable ASCII words separated by spaces or tabs, and
    // no keyword repeats (fuzz cloud_pcd: a second POINTS line made PCL allocate 16.8 GB).
    if (line.empty() || line.front() == ' ' || line.front() == '\t' || line.back() == ' ' || line.back() == '\t') {
      throw fail("blank, or leading or trailing whitespace (PCL reads such a header differently)");
    }
    for (const char c : line) {
      if (c != '\t' && (c < 0x20 || c > 0x7E)) {
        throw fail(fmt::format("byte 0x{:02x} is not printable ASCII", static_cast<unsigned char>(c)));
      }
    }
    std::istringstream words(line);
    std::string key;
    words >> key;
    const std::string seen_as = key == "COLUMNS" ? "FIELDS" : key;
    if (std::find(seen_keys.begin(), seen_keys.end(), seen_as) != seen_keys.end()) {
      throw fail(fmt::format("{} given twice", key));
    }
    seen_keys.push_back(seen_as);
    if (key == "VERSION" || key == "VIEWPOINT") continue;
    if (key == "FIELDS" || key == "COLUMNS") {
      for (std::string name; words >> name;) h.fields.push_back(name);
    } else if (key == "SIZE") {
      for (std::string v; words >> v;) {
        if (v != "1" && v != "2" && v != "4" && v != "8") throw fail(fmt::format("SIZE {} is not 1, 2, 4 or 8", v));
        h.sizes.push_back(static_cast<std::size_t>(std::stoi(v)));
      }
    } else if (key == "TYPE") {
      for (std::string v; words >> v;) {
        if (v != "F" && v != "I" && v != "U") throw fail(fmt::format("TYPE {} is not F, I or U", v));
        h.types.push_back(v[0]);
      }
    } else if (key == "COUNT") {
      for (std::string v; words >> v;) {
        std::istringstream one(v);
        const auto c = parse_count(one, "COUNT");
        if (c == 0 || c > 4096) throw fail(fmt::format("COUNT {} out of range", c));
        h.counts.push_back(static_cast<std::size_t>(c));
      }
    } else if (key == "WIDTH") {
      h.width = parse_count(words, "WIDTH");
    } else if (key == "HEIGHT") {
      h.height = parse_count(words, "HEIGHT");
    } else if (key == "POINTS") {
      h.points = parse_count(words, "POINTS");
      h.have_points = true;
    } else if (key == "DATA") {
      words >> h.data;
      if (h.data != "ascii" && h.data != "binary" && h.data != "binary_compressed") {
        throw fail(fmt::format("DATA '{}' is not ascii, binary or binary_compressed", h.data));
      }
      // At the end of the file (no newline after DATA) tellg() is -1: the body is empty.
      h.body =
          offset < 0 ? static_cast<std::size_t>(std::filesystem::file_size(path)) : static_cast<std::size_t>(offset);
      break;
    } else {
      throw fail(fmt::format("unknown keyword '{}' (not a PCD file?)", key));
    }
  }
  if (h.data.empty()) throw InputError(fmt::format("{}: PCD header has no DATA line (not a PCD file?)", path.string()));
  if (h.counts.empty()) h.counts.assign(h.fields.size(), 1);
  if (h.fields.empty() || h.sizes.size() != h.fields.size() || h.types.size() != h.fields.size() ||
      h.counts.size() != h.fields.size()) {
    throw InputError(
        fmt::format("{}: PCD header has {} FIELDS, {} SIZE, {} TYPE and {} COUNT entries, expected equal "
                    "non-zero counts",
                    path.string(), h.fields.size(), h.sizes.size(), h.types.size(), h.counts.size()));
  }
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    if (h.types[i] == 'F' && h.sizes[i] != 4 && h.sizes[i] != 8) {
      throw InputError(
          fmt::format("{}: PCD field {} is F of size {}, expected 4 or 8", path.string(), h.fields[i], h.sizes[i]));
    }
  }
  if (h.height == 0) h.height = 1;
  if (h.width == 0 || h.width > std::numeric_limits<int>::max() || h.height > std::numeric_limits<int>::max() ||
      h.width * h.height > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) {
    throw InputError(fmt::format("{}: PCD WIDTH {} x HEIGHT {} is out of range", path.string(), h.width, h.height));
  }
  if (h.have_points && h.points != h.width * h.height) {
    throw InputError(
        fmt::format("{}: PCD POINTS {} is not WIDTH {} x HEIGHT {}", path.string(), h.points, h.width, h.height));
  }
  h.points = h.width * h.height;
  return h;
}

// PCL's readHeader does not stop at the DATA line: it goes on reading lines, skipping empty
// ones and those starting with '#', and parses every one that starts with a header keyword,
// even inside the binary data (bytes that spell "COLUMNS..." replace the fields it has sized
// its buffers for; found by fuzz/cloud_pcd_fuzz.cc as a heap-use-after-free inside PCL). A
// binary body that PCL would read as header lines is refused before PCL sees it.
void CheckBinaryBodyIsNotHeader(const PcdHeader& h, const std::filesystem::path& path) {
  static const char* const kPclKeywords[] = {"VERSION", "FIELDS", "COLUMNS", "SIZE",   "TYPE", "COUNT",
                                             "WIDTH",   "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.body));
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream words(line);
    std::string first;
    words >> first;  // as PCL does: leading whitespace skipped
    if (line.empty()) continue;
    if (first.empty()) return;  // PCL stops at a blank line
    if (first[0] == '#') continue;
    for (const char* keyword : kPclKeywords) {
      if (first.rfind(keyword, 0) == 0) {
        throw InputError(fmt::format("{}: PCD binary data starts with '{}', which PCL would read as a header line "
                                     "(corrupt file)",
                                     path.string(), keyword));
      }
    }
    return;
  }
}

void CheckBodySize(const PcdHeader& h, const std::filesystem::path& path) {
  const std::uintmax_t file_size = std::filesystem::file_size(path);
  const std::uintmax_t body = file_size > h.body ? file_size - h.body : 0;
  std::size_t point_size = 0, values = 0;
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    point_size += h.sizes[i] * h.counts[i];
    values += h.counts[i];
  }
  const long double needed = static_cast<long double>(h.points) * point_size;
  const auto too_small = [&](const std::string& detail) {
    return InputError(
        fmt::format("{}: PCD header claims {} points ({} data), but the file holds only {} bytes of data "
                    "(truncated or corrupt)",
                    path.string(), h.points, detail, body));
  };
  if (h.data == "binary") {
    if (needed > static_cast<long double>(body))
      throw too_small(fmt::format("{:.0f} bytes", static_cast<double>(needed)));
  } else if (h.data == "ascii") {
    // At least one character and one separator per value.
    if (static_cast<long double>(h.points) * values * 2.0L > static_cast<long double>(body) + 1.0L) {
      throw too_small(fmt::format("{} ascii values", static_cast<double>(h.points * values)));
    }
  } else {
    std::ifstream in(path, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(h.body));
    std::uint32_t sizes[2] = {0, 0};
    in.read(reinterpret_cast<char*>(sizes), sizeof(sizes));
    if (in.gcount() != sizeof(sizes)) throw too_small("a compressed block");
    const std::uint32_t compressed = sizes[0], uncompressed = sizes[1];
    if (compressed > body - sizeof(sizes)) {
      throw InputError(fmt::format("{}: PCD compressed block claims {} bytes, but the file holds only {}",
                                   path.string(), compressed, body - sizeof(sizes)));
    }
    if (static_cast<long double>(uncompressed) != needed) {
      throw InputError(
          fmt::format("{}: PCD compressed block unpacks to {} bytes, but {} points of {} bytes need {:.0f}",
                      path.string(), uncompressed, h.points, point_size, static_cast<double>(needed)));
    }
    if (needed > kMaxLzfExpansion * compressed + 64.0L) {
      throw InputError(fmt::format("{}: PCD compressed block of {} bytes cannot unpack to {} bytes", path.string(),
                                   compressed, uncompressed));
    }
  }
}

double ReadField(const pcl::PCLPointCloud2& cloud, std::size_t point, const pcl::PCLPointField& field) {
  const std::uint8_t* at = cloud.data.data() + point * cloud.point_step + field.offset;
  if (field.datatype == pcl::PCLPointField::FLOAT32) {
    float v;
    std::memcpy(&v, at, sizeof(v));
    return v;
  }
  double v;
  std::memcpy(&v, at, sizeof(v));
  return v;
}

const pcl::PCLPointField* FindField(const pcl::PCLPointCloud2& cloud, const std::string& name,
                                    const std::filesystem::path& path) {
  for (const auto& field : cloud.fields) {
    if (field.name != name) continue;
    if (field.datatype != pcl::PCLPointField::FLOAT32 && field.datatype != pcl::PCLPointField::FLOAT64) {
      throw InputError(fmt::format("{}: PCD field '{}' is not a float, expected F 4 or F 8", path.string(), name));
    }
    return &field;
  }
  return nullptr;
}

// Values of x, y, z and (optionally) the normal of every point, in file order.
struct PcdValues {
  std::size_t width = 0, height = 1;
  std::vector<double> xyz;      // 3 per point
  std::vector<double> normals;  // 3 per point, or empty
};

// ASCII bodies are parsed here, not by PCL: PCL turns a field it cannot parse into 0
// without a word (atof), glide names the line instead.
PcdValues ReadAsciiBody(const PcdHeader& h, const std::filesystem::path& path) {
  std::vector<std::size_t> first_value(h.fields.size());
  std::size_t values = 0;
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    first_value[i] = values;
    values += h.counts[i];
  }
  const auto index_of = [&](const char* name) -> long {
    for (std::size_t i = 0; i < h.fields.size(); ++i) {
      if (h.fields[i] == name) {
        if (h.types[i] != 'F') {
          throw InputError(fmt::format("{}: PCD field '{}' is not a float, expected F 4 or F 8", path.string(), name));
        }
        return static_cast<long>(first_value[i]);
      }
    }
    return -1;
  };
  const long ix = index_of("x"), iy = index_of("y"), iz = index_of("z");
  if (ix < 0 || iy < 0 || iz < 0) throw InputError(fmt::format("{}: PCD has no x, y, z fields", path.string()));
  const long inx = index_of("normal_x"), iny = index_of("normal_y"), inz = index_of("normal_z");
  const bool normals = inx >= 0 && iny >= 0 && inz >= 0;
  const std::size_t wanted[6] = {static_cast<std::size_t>(ix),  static_cast<std::size_t>(iy),
                                 static_cast<std::size_t>(iz),  static_cast<std::size_t>(inx),
                                 static_cast<std::size_t>(iny), static_cast<std::size_t>(inz)};
  PcdValues out;
  out.width = h.width;
  out.height = h.height;
  out.xyz.reserve(3 * h.points);
  if (normals) out.normals.reserve(3 * h.points);
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(h.body));
  std::string line;
  std::size_t line_number = 0, rows = 0;
  // Line numbers count from the top of the file: the header's lines first.
  {
    std::ifstream head(path, std::ios::binary);
    std::string skipped;
    std::size_t consumed = 0;
    while (consumed < h.body && std::getline(head, skipped)) {
      consumed += skipped.size() + 1;
      ++line_number;
    }
  }
  std::vector<double> row(values);
  while (std::getline(in, line)) {
    ++line_number;
    std::size_t pos = 0, count = 0;
    const auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
    while (true) {
      while (pos < line.size() && is_space(line[pos])) ++pos;
      if (pos >= line.size()) break;
      std::size_t end = pos;
      while (end < line.size() && !is_space(line[end])) ++end;
      if (count >= values) {
        throw InputError(fmt::format("{}: line {}: more than {} values", path.string(), line_number, values));
      }
      double value = 0.0;
      const auto r = std::from_chars(line.data() + pos, line.data() + end, value);
      if (r.ec != std::errc() || r.ptr != line.data() + end) {
        throw InputError(fmt::format("{}: line {}: '{}' is not a number (corrupt PCD data)", path.string(), line_number,
                                     line.substr(pos, std::min<std::size_t>(end - pos, 40))));
      }
      row[count++] = value;
      pos = end;
    }
    if (count == 0) continue;
    if (count != values) {
      throw InputError(fmt::format("{}: line {}: {} values, expected {} (corrupt PCD data)", path.string(), line_number,
                                   count, values));
    }
    if (++rows > h.points) {
      throw InputError(
          fmt::format("{}: line {}: more points than the header's {}", path.string(), line_number, h.points));
    }
    for (int k = 0; k < 3; ++k) out.xyz.push_back(row[wanted[k]]);
    if (normals) {
      for (int k = 3; k < 6; ++k) out.normals.push_back(row[wanted[k]]);
    }
  }
  if (rows != h.points) {
    throw InputError(fmt::format("{}: PCD data holds {} points, header says {} (truncated or corrupt)", path.string(),
                                 rows, h.points));
  }
  return out;
}

PcdValues ReadBinaryBody(const std::filesystem::path& path) {
  pcl::PCLPointCloud2 raw;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0;
  pcl::PCDReader reader;
  if (reader.read(path.string(), raw, origin, orientation, version) < 0) {
    throw InputError(fmt::format("{}: PCL could not read the PCD data (corrupt file)", path.string()));
  }
  const std::size_t n = static_cast<std::size_t>(raw.width) * raw.height;
  if (raw.data.size() < n * raw.point_step) {
    throw InputError(fmt::format("{}: PCD data holds fewer points than WIDTH x HEIGHT", path.string()));
  }
  const pcl::PCLPointField* x = FindField(raw, "x", path);
  const pcl::PCLPointField* y = FindField(raw, "y", path);
  const pcl::PCLPointField* z = FindField(raw, "z", path);
  if (!x || !y || !z) throw InputError(fmt::format("{}: PCD has no x, y, z fields", path.string()));
  const pcl::PCLPointField* nx = FindField(raw, "normal_x", path);
  const pcl::PCLPointField* ny = FindField(raw, "normal_y", path);
  const pcl::PCLPointField* nz = FindField(raw, "normal_z", path);
  const bool normals = nx && ny && nz;
  PcdValues out;
  out.width = raw.width;
  out.height = raw.height;
  out.xyz.reserve(3 * n);
  if (normals) out.normals.reserve(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    out.xyz.insert(out.xyz.end(), {ReadField(raw, i, *x), ReadField(raw, i, *y), ReadField(raw, i, *z)});
    if (normals)
      out.normals.insert(out.normals.end(), {ReadField(raw, i, *nx), ReadField(raw, i, *ny), ReadField(raw, i, *nz)});
  }
  return out;
}

}  // namespace

SurfaceCloud ReadCloudPcd(const std::filesystem::path& path) {
  const PcdHeader header = ParsePcdHeader(path);
  CheckBodySize(header, path);
  if (header.data != "ascii") CheckBinaryBodyIsNotHeader(header, path);
  const PcdValues values = header.data == "ascii" ? ReadAsciiBody(header, path) : ReadBinaryBody(path);
  const std::size_t n = values.xyz.size() / 3;
  const bool organized = values.height > 1;
  const bool normals = !values.normals.empty();

  // Unorganized clouds drop points without a reading; organized ones keep them as NaN.
  std::vector<std::size_t> keep;
  keep.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (organized || (std::isfinite(values.xyz[3 * i]) && std::isfinite(values.xyz[3 * i + 1]) &&
                      std::isfinite(values.xyz[3 * i + 2]))) {
      keep.push_back(i);
    }
  }
  SurfaceCloud cloud;
  const auto count = static_cast<Eigen::Index>(keep.size());
  cloud.points.resize(3, count);
  if (normals) cloud.normals.resize(3, count);
  for (Eigen::Index k = 0; k < count; ++k) {
    const std::size_t i = keep[static_cast<std::size_t>(k)];
    cloud.points.col(k) << values.xyz[3 * i], values.xyz[3 * i + 1], values.xyz[3 * i + 2];
    if (normals) cloud.normals.col(k) << values.normals[3 * i], values.normals[3 * i + 1], values.normals[3 * i + 2];
  }
  cloud.width = organized ? static_cast<int>(values.width) : static_cast<int>(count);
  cloud.height = organized ? static_cast<int>(values.height) : 1;
  return cloud;
}

void WriteCloudPcd(const std::filesystem::path& path, const SurfaceCloud& cloud) {
  const Eigen::Index n = cloud.points.cols();
  const bool organized = cloud.height > 1;
  if (organized && static_cast<Eigen::Index>(cloud.width) * cloud.height != n) {
    throw InputError(
        fmt::format("{}: organized cloud is {}x{} but holds {} points", path.string(), cloud.width, cloud.height, n));
  }
  pcl::PCLPointCloud2 raw;
  raw.width = organized ? static_cast<std::uint32_t>(cloud.width) : static_cast<std::uint32_t>(n);
  raw.height = organized ? static_cast<std::uint32_t>(cloud.height) : 1;
  const bool normals = cloud.has_normals();
  const char* names[] = {"x", "y", "z", "normal_x", "normal_y", "normal_z"};
  const int fields = normals ? 6 : 3;
  for (int f = 0; f < fields; ++f) {
    pcl::PCLPointField field;
    field.name = names[f];
    field.offset = static_cast<std::uint32_t>(4 * f);
    field.datatype = pcl::PCLPointField::FLOAT32;
    field.count = 1;
    raw.fields.push_back(field);
  }
  raw.point_step = static_cast<std::uint32_t>(4 * fields);
  raw.row_step = raw.point_step * raw.width;
  raw.data.resize(static_cast<std::size_t>(raw.point_step) * static_cast<std::size_t>(n));
  bool dense = true;
  for (Eigen::Index i = 0; i < n; ++i) {
    float values[6];
    for (int k = 0; k < 3; ++k) values[k] = static_cast<float>(cloud.points(k, i));
    if (normals) {
      for (int k = 0; k < 3; ++k) values[3 + k] = static_cast<float>(cloud.normals(k, i));
    }
    if (!cloud.points.col(i).allFinite()) dense = false;
    std::memcpy(raw.data.data() + static_cast<std::size_t>(i) * raw.point_step, values, raw.point_step);
  }
  raw.is_dense = dense;
  AtomicOutput output(path);
  pcl::PCDWriter writer;
  if (writer.writeBinary(output.temp_path().string(), raw) != 0) {
    throw Error(fmt::format("{}: PCL could not write the PCD file", path.string()));
  }
  output.Commit();
}

}  // namespace glide::internal
