// PLY meshes and clouds (docs/formats.md): ascii, binary_little_endian, binary_big_endian.
//
// Written by hand: Debian 12 packages no stand-alone PLY library, and PCL's PLYReader
// trusts the header's element counts (a 10^9-vertex header in a 1 kB file makes it
// allocate gigabytes). Here every count is checked against the bytes the file holds
// before anything is allocated.

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cctype>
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
#include "io/formats.h"

namespace glide {
namespace {

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };
enum class PlyType { kInt8, kUInt8, kInt16, kUInt16, kInt32, kUInt32, kFloat32, kFloat64 };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::kUInt8;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  [[nodiscard]] int Find(const std::string& name_wanted) const {
    for (std::size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == name_wanted && !properties[i].is_list) return static_cast<int>(i);
    }
    return -1;
  }
};

struct PlyFile {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::string bytes;     // the whole file
  std::size_t body = 0;  // offset of the first byte after end_header
};

std::size_t TypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUInt8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUInt16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUInt32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 1;
}

bool ParseType(const std::string& name, PlyType* type) {
  static const std::pair<const char*, PlyType> kNames[] = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUInt8},
      {"uint8", PlyType::kUInt8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUInt16},  {"uint16", PlyType::kUInt16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUInt32},     {"uint32", PlyType::kUInt32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [text, value] : kNames) {
    if (name == text) {
      *type = value;
      return true;
    }
  }
  return false;
}

std::string ReadWholeFile(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw InputError(fmt::format("{}: file not found", path.string()));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open file", path.string()));
  std::string bytes(static_cast<std::size_t>(std::filesystem::file_size(path)), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (in.gcount() != static_cast<std::streamsize>(bytes.size())) {
    throw InputError(fmt::format("{}: read error", path.string()));
  }
  return bytes;
}

PlyFile ParseHeader(const std::filesystem::path& path) {
  PlyFile ply;
  ply.bytes = ReadWholeFile(path);
  const std::string& b = ply.bytes;
  const auto fail = [&](std::size_t line, const std::string& what) -> InputError {
    return InputError(fmt::format("{}: PLY header line {}: {}", path.string(), line, what));
  };
  std::size_t pos = 0;
  std::size_t line_number = 0;
  bool have_format = false;
  bool ended = false;
  // A header longer than this is not a PLY header.
  constexpr std::size_t kMaxHeaderBytes = 1 << 20;
  while (pos < b.size() && pos < kMaxHeaderBytes) {
    std::size_t end = b.find('\n', pos);
    if (end == std::string::npos) break;
    std::string line = b.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (line_number == 1) {
      if (keyword != "ply")
        throw InputError(fmt::format("{}: not a PLY file (first line is not 'ply')", path.string()));
      continue;
    }
    if (keyword.empty() || keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      std::string format, version;
      words >> format >> version;
      if (format == "ascii")
        ply.format = PlyFormat::kAscii;
      else if (format == "binary_little_endian")
        ply.format = PlyFormat::kBinaryLittle;
      else if (format == "binary_big_endian")
        ply.format = PlyFormat::kBinaryBig;
      else
        throw fail(line_number, fmt::format("unknown format '{}'", format));
      have_format = true;
    } else if (keyword == "element") {
      PlyElement element;
      std::string count_text;
      words >> element.name >> count_text;
      const auto r = std::from_chars(count_text.data(), count_text.data() + count_text.size(), element.count);
      if (element.name.empty() || count_text.empty() || r.ec != std::errc() ||
          r.ptr != count_text.data() + count_text.size()) {
        throw fail(line_number, fmt::format("bad element line '{}'", line));
      }
      ply.elements.push_back(element);
    } else if (keyword == "property") {
      if (ply.elements.empty()) throw fail(line_number, "property before any element");
      PlyProperty property;
      std::string type;
      words >> type;
      if (type == "list") {
        std::string count_type, item_type;
        words >> count_type >> item_type >> property.name;
        property.is_list = true;
        if (!ParseType(count_type, &property.count_type) || !ParseType(item_type, &property.type) ||
            property.count_type == PlyType::kFloat32 || property.count_type == PlyType::kFloat64) {
          throw fail(line_number, fmt::format("bad list property '{}'", line));
        }
      } else {
        words >> property.name;
        if (!ParseType(type, &property.type)) throw fail(line_number, fmt::format("unknown property type '{}'", type));
      }
      if (property.name.empty()) throw fail(line_number, "property without a name");
      ply.elements.back().properties.push_back(property);
    } else if (keyword == "end_header") {
      ended = true;
      break;
    } else {
      throw fail(line_number, fmt::format("unknown keyword '{}'", keyword));
    }
  }
  if (!ended) throw InputError(fmt::format("{}: PLY header has no end_header line (truncated?)", path.string()));
  if (!have_format) throw InputError(fmt::format("{}: PLY header has no format line", path.string()));
  ply.body = pos;

  // Every row needs at least this many bytes: binary, the sum of its scalar and list-count
  // sizes; ascii, one digit and one separator per property. Checked before allocating.
  const std::size_t available = b.size() - ply.body;
  long double needed = 0.0L;
  for (const auto& element : ply.elements) {
    std::size_t row = 0;
    for (const auto& p : element.properties) {
      row += ply.format == PlyFormat::kAscii ? 2 : TypeSize(p.is_list ? p.count_type : p.type);
    }
    needed += static_cast<long double>(row) * static_cast<long double>(element.count);
  }
  // The last ascii value may lack its trailing separator.
  if (needed > static_cast<long double>(available) + 1.0L) {
    std::string counts;
    for (const auto& element : ply.elements) counts += fmt::format(" {} {}", element.count, element.name);
    throw InputError(
        fmt::format("{}: PLY header claims{}, which needs at least {:.0f} bytes of data, but the file has "
                    "only {} (truncated or corrupt)",
                    path.string(), counts, static_cast<double>(needed), available));
  }
  return ply;
}

// Reads the values of a PLY body in order; binary or ascii.
class PlyCursor {
 public:
  PlyCursor(const PlyFile& ply, const std::filesystem::path& path) : ply_(ply), path_(path), pos_(ply.body) {}

  double Read(PlyType type) {
    if (ply_.format == PlyFormat::kAscii) return ReadAscii();
    const std::size_t size = TypeSize(type);
    if (pos_ + size > ply_.bytes.size()) Truncated();
    unsigned char raw[8];
    std::memcpy(raw, ply_.bytes.data() + pos_, size);
    pos_ += size;
    const bool big = ply_.format == PlyFormat::kBinaryBig;
    if (big != (std::endian::native == std::endian::big)) std::reverse(raw, raw + size);
    switch (type) {
      case PlyType::kInt8:
        return static_cast<double>(static_cast<std::int8_t>(raw[0]));
      case PlyType::kUInt8:
        return static_cast<double>(raw[0]);
      case PlyType::kInt16:
        return Bits<std::int16_t>(raw);
      case PlyType::kUInt16:
        return Bits<std::uint16_t>(raw);
      case PlyType::kInt32:
        return Bits<std::int32_t>(raw);
      case PlyType::kUInt32:
        return Bits<std::uint32_t>(raw);
      case PlyType::kFloat32:
        return Bits<float>(raw);
      case PlyType::kFloat64:
        return Bits<double>(raw);
    }
    return 0.0;
  }

  [[nodiscard]] std::size_t remaining() const { return ply_.bytes.size() - pos_; }
  [[noreturn]] void Truncated() const {
    throw InputError(fmt::format("{}: PLY data ends early (truncated file)", path_.string()));
  }

 private:
  template <typename T>
  static double Bits(const unsigned char* raw) {
    T value;
    std::memcpy(&value, raw, sizeof(T));
    return static_cast<double>(value);
  }

  double ReadAscii() {
    const std::string& b = ply_.bytes;
    while (pos_ < b.size() && std::isspace(static_cast<unsigned char>(b[pos_]))) ++pos_;
    if (pos_ >= b.size()) Truncated();
    std::size_t end = pos_;
    while (end < b.size() && !std::isspace(static_cast<unsigned char>(b[end]))) ++end;
    double value = 0.0;
    const char* begin = b.data() + pos_;
    if (*begin == '+') ++begin;
    const auto r = std::from_chars(begin, b.data() + end, value);
    if (r.ec != std::errc() || r.ptr != b.data() + end) {
      throw InputError(fmt::format("{}: PLY ascii value '{}' at byte {} is not a number", path_.string(),
                                   b.substr(pos_, std::min<std::size_t>(end - pos_, 40)), pos_));
    }
    pos_ = end;
    return value;
  }

  const PlyFile& ply_;
  const std::filesystem::path& path_;
  std::size_t pos_;
};

struct PlyContent {
  Eigen::Matrix3Xd vertices;
  Eigen::Matrix3Xd normals;  // 3 x 0 when the vertices have none
  std::vector<Eigen::Vector3i> triangles;
  bool has_faces = false;
};

// Reads vertices (x, y, z and optional nx, ny, nz) and faces (triangulated); skips every
// other element and property.
PlyContent ReadPly(const std::filesystem::path& path, bool want_faces) {
  const PlyFile ply = ParseHeader(path);
  PlyCursor cursor(ply, path);
  PlyContent content;
  bool have_vertices = false;
  for (const auto& element : ply.elements) {
    // Rows without properties hold no bytes: nothing to read (and a huge count must not spin).
    if (element.properties.empty() && element.name != "vertex") continue;
    const bool is_vertex = element.name == "vertex";
    const bool is_face = element.name == "face";
    int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, iface = -1;
    if (is_vertex) {
      if (have_vertices) throw InputError(fmt::format("{}: PLY has two vertex elements", path.string()));
      ix = element.Find("x"), iy = element.Find("y"), iz = element.Find("z");
      if (ix < 0 || iy < 0 || iz < 0) {
        throw InputError(fmt::format("{}: PLY vertex element lacks x, y or z", path.string()));
      }
      inx = element.Find("nx"), iny = element.Find("ny"), inz = element.Find("nz");
      if (inx < 0) inx = element.Find("normal_x"), iny = element.Find("normal_y"), inz = element.Find("normal_z");
      if (inx < 0 || iny < 0 || inz < 0) inx = iny = inz = -1;
      if (element.count > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) {
        throw InputError(
            fmt::format("{}: PLY claims {} vertices, more than glide handles", path.string(), element.count));
      }
      content.vertices.resize(3, static_cast<Eigen::Index>(element.count));
      if (inx >= 0) content.normals.resize(3, static_cast<Eigen::Index>(element.count));
      have_vertices = true;
    }
    if (is_face) {
      content.has_faces = true;
      for (std::size_t i = 0; i < element.properties.size(); ++i) {
        const auto& p = element.properties[i];
        if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) iface = static_cast<int>(i);
      }
      if (want_faces && iface < 0) {
        throw InputError(fmt::format("{}: PLY face element has no 'vertex_indices' list", path.string()));
      }
      if (want_faces) content.triangles.reserve(static_cast<std::size_t>(element.count));
    }
    std::vector<double> row(element.properties.size(), 0.0);
    std::vector<long long> polygon;
    for (std::uint64_t r = 0; r < element.count; ++r) {
      for (std::size_t i = 0; i < element.properties.size(); ++i) {
        const auto& p = element.properties[i];
        if (!p.is_list) {
          row[i] = cursor.Read(p.type);
          continue;
        }
        const double count_value = cursor.Read(p.count_type);
        if (count_value < 0 || count_value != std::floor(count_value)) {
          throw InputError(
              fmt::format("{}: PLY {} {}: list length {} is not a count", path.string(), element.name, r, count_value));
        }
        // Checked before the cast: an ascii count can be any number (1e300, inf).
        const std::size_t min_item = ply.format == PlyFormat::kAscii ? 2 : TypeSize(p.type);
        if (count_value * static_cast<double>(min_item) > static_cast<double>(cursor.remaining()) + 1.0) {
          cursor.Truncated();
        }
        const auto count = static_cast<std::uint64_t>(count_value);
        const bool keep = want_faces && is_face && static_cast<int>(i) == iface;
        if (keep) polygon.clear();
        for (std::uint64_t k = 0; k < count; ++k) {
          const double value = cursor.Read(p.type);
          if (keep) {
            // Checked before the cast to long long (ascii or float indices can be 1e300).
            if (value != std::floor(value) || std::abs(value) > 1e18) {
              throw InputError(fmt::format("{}: PLY face {}: index {} is not a vertex index", path.string(), r, value));
            }
            polygon.push_back(static_cast<long long>(value));
          }
        }
        if (keep) {
          if (polygon.size() < 3) {
            throw InputError(
                fmt::format("{}: PLY face {} has {} vertices, expected 3 or more", path.string(), r, polygon.size()));
          }
          // Polygons are split as a fan from their first vertex (exact for triangles and
          // convex quads, the polygons scanners and MeshLab write).
          for (std::size_t k = 1; k + 1 < polygon.size(); ++k) {
            Eigen::Vector3i t;
            for (int j = 0; j < 3; ++j) {
              const long long index = j == 0 ? polygon[0] : polygon[k + static_cast<std::size_t>(j) - 1];
              if (index < 0 || index >= content.vertices.cols()) {
                throw InputError(fmt::format("{}: PLY face {} uses vertex {}, but there are {} vertices", path.string(),
                                             r, index, content.vertices.cols()));
              }
              t[j] = static_cast<int>(index);
            }
            content.triangles.push_back(t);
          }
        }
      }
      if (is_vertex) {
        const auto c = static_cast<Eigen::Index>(r);
        content.vertices.col(c) << row[ix], row[iy], row[iz];
        if (!content.vertices.col(c).allFinite()) {
          throw InputError(
              fmt::format("{}: PLY vertex {} is not finite ({}, {}, {})", path.string(), r, row[ix], row[iy], row[iz]));
        }
        if (inx >= 0) {
          content.normals.col(c) << row[inx], row[iny], row[inz];
          if (!content.normals.col(c).allFinite()) {
            throw InputError(fmt::format("{}: PLY vertex {} has a non-finite normal", path.string(), r));
          }
        }
      }
    }
  }
  if (!have_vertices) throw InputError(fmt::format("{}: PLY has no vertex element", path.string()));
  return content;
}

void WritePlyBinary(const std::filesystem::path& path, const Eigen::Matrix3Xd& vertices,
                    const Eigen::Matrix3Xd* normals, const Eigen::Matrix3Xi* triangles) {
  static_assert(std::endian::native == std::endian::little, "glide writes PLY as binary_little_endian");
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "ply\nformat binary_little_endian 1.0\ncomment written by glide\n";
    out << "element vertex " << vertices.cols() << "\nproperty float x\nproperty float y\nproperty float z\n";
    if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
    if (triangles) out << "element face " << triangles->cols() << "\nproperty list uchar int vertex_indices\n";
    out << "end_header\n";
    std::vector<float> row;
    for (Eigen::Index i = 0; i < vertices.cols(); ++i) {
      row.clear();
      for (int k = 0; k < 3; ++k) row.push_back(static_cast<float>(vertices(k, i)));
      if (normals) {
        for (int k = 0; k < 3; ++k) row.push_back(static_cast<float>((*normals)(k, i)));
      }
      out.write(reinterpret_cast<const char*>(row.data()), static_cast<std::streamsize>(row.size() * sizeof(float)));
    }
    if (triangles) {
      for (Eigen::Index i = 0; i < triangles->cols(); ++i) {
        const char three = 3;
        const std::int32_t t[3] = {(*triangles)(0, i), (*triangles)(1, i), (*triangles)(2, i)};
        out.write(&three, 1);
        out.write(reinterpret_cast<const char*>(t), sizeof(t));
      }
    }
  });
}

}  // namespace

void ValidateMesh(const TriangleMesh& mesh, const std::string& what) {
  if (mesh.vertices.cols() == 0) throw InputError(fmt::format("{}: mesh has no vertices", what));
  if (mesh.triangles.cols() == 0) throw InputError(fmt::format("{}: mesh has no triangles", what));
  for (Eigen::Index i = 0; i < mesh.vertices.cols(); ++i) {
    if (!mesh.vertices.col(i).allFinite()) throw InputError(fmt::format("{}: mesh vertex {} is not finite", what, i));
  }
  for (Eigen::Index i = 0; i < mesh.triangles.cols(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.triangles(k, i);
      if (index < 0 || index >= mesh.vertices.cols()) {
        throw InputError(fmt::format("{}: triangle {} uses vertex {}, but there are {} vertices", what, i, index,
                                     mesh.vertices.cols()));
      }
    }
  }
}

TriangleMesh ReadMeshPly(const std::filesystem::path& path) {
  PlyContent content = ReadPly(path, /*want_faces=*/true);
  if (!content.has_faces || content.triangles.empty()) {
    throw InputError(
        fmt::format("{}: PLY has no faces, expected a triangle mesh (read it as a cloud instead)", path.string()));
  }
  TriangleMesh mesh;
  mesh.vertices = std::move(content.vertices);
  mesh.triangles.resize(3, static_cast<Eigen::Index>(content.triangles.size()));
  for (std::size_t i = 0; i < content.triangles.size(); ++i) {
    mesh.triangles.col(static_cast<Eigen::Index>(i)) = content.triangles[i];
  }
  ValidateMesh(mesh, path.string());
  return mesh;
}

void WriteMeshPly(const std::filesystem::path& path, const TriangleMesh& mesh) {
  ValidateMesh(mesh, path.string());
  WritePlyBinary(path, mesh.vertices, nullptr, &mesh.triangles);
}

namespace internal {

SurfaceCloud ReadCloudPly(const std::filesystem::path& path) {
  PlyContent content = ReadPly(path, /*want_faces=*/false);
  SurfaceCloud cloud;
  cloud.points = std::move(content.vertices);
  cloud.normals = content.normals.cols() == cloud.points.cols() ? std::move(content.normals) : Eigen::Matrix3Xd(3, 0);
  cloud.width = static_cast<int>(cloud.points.cols());
  cloud.height = 1;
  return cloud;
}

void WriteCloudPly(const std::filesystem::path& path, const SurfaceCloud& cloud) {
  // PLY holds unorganized clouds only: the points without a reading (NaN) are left out.
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < cloud.points.cols(); ++i) {
    if (!cloud.points.col(i).allFinite()) continue;
    if (cloud.has_normals() && !cloud.normals.col(i).allFinite()) {
      throw InputError(fmt::format("{}: point {} has a non-finite normal; PLY clouds need finite normals (use .pcd)",
                                   path.string(), i));
    }
    keep.push_back(i);
  }
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(keep.size()));
  Eigen::Matrix3Xd normals(3, cloud.has_normals() ? points.cols() : 0);
  for (std::size_t k = 0; k < keep.size(); ++k) {
    points.col(static_cast<Eigen::Index>(k)) = cloud.points.col(keep[k]);
    if (cloud.has_normals()) normals.col(static_cast<Eigen::Index>(k)) = cloud.normals.col(keep[k]);
  }
  WritePlyBinary(path, points, cloud.has_normals() ? &normals : nullptr, nullptr);
}

}  // namespace internal
}  // namespace glide
