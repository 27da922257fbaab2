// ReadCloud / WriteCloud: the cloud format is chosen by the file's extension
// (.pcd, .ply, .csv; docs/formats.md). The CSV format lives here.

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>

#include "io/atomic_file.h"
#include "io/cloud_internal.h"
#include "io/csv_table.h"
#include "io/error.h"
#include "io/formats.h"

namespace glide {
namespace {

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

SurfaceCloud ReadCloudCsv(const std::filesystem::path& path) {
  const internal::CsvTable table = internal::ReadNumericCsv(path, {"x", "y", "z"}, /*exact=*/false);
  const int cx = table.Find("x"), cy = table.Find("y"), cz = table.Find("z");
  const int cnx = table.Find("nx"), cny = table.Find("ny"), cnz = table.Find("nz");
  const int normal_columns = (cnx >= 0) + (cny >= 0) + (cnz >= 0);
  if (normal_columns != 0 && normal_columns != 3) {
    throw InputError(fmt::format("{}: header has only some of nx, ny, nz, expected all three or none", path.string()));
  }
  SurfaceCloud cloud;
  const auto n = static_cast<Eigen::Index>(table.rows);
  cloud.points.resize(3, n);
  if (normal_columns == 3) cloud.normals.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto r = static_cast<std::size_t>(i);
    cloud.points.col(i) << table.at(r, cx), table.at(r, cy), table.at(r, cz);
    if (normal_columns == 3) cloud.normals.col(i) << table.at(r, cnx), table.at(r, cny), table.at(r, cnz);
  }
  cloud.width = static_cast<int>(n);
  cloud.height = 1;
  return cloud;
}

void WriteCloudCsv(const std::filesystem::path& path, const SurfaceCloud& cloud) {
  using internal::FormatNumber;
  const bool normals = cloud.has_normals();
  // CSV holds unorganized clouds only: the points without a reading (NaN) are left out.
  for (Eigen::Index i = 0; i < cloud.points.cols(); ++i) {
    if (normals && cloud.points.col(i).allFinite() && !cloud.normals.col(i).allFinite()) {
      throw InputError(fmt::format("{}: point {} has a non-finite normal; CSV clouds need finite normals (use .pcd)",
                                   path.string(), i));
    }
  }
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << (normals ? "x,y,z,nx,ny,nz\n" : "x,y,z\n");
    for (Eigen::Index i = 0; i < cloud.points.cols(); ++i) {
      if (!cloud.points.col(i).allFinite()) continue;
      out << FormatNumber(cloud.points(0, i)) << ',' << FormatNumber(cloud.points(1, i)) << ','
          << FormatNumber(cloud.points(2, i));
      if (normals) {
        out << ',' << FormatNumber(cloud.normals(0, i)) << ',' << FormatNumber(cloud.normals(1, i)) << ','
            << FormatNumber(cloud.normals(2, i));
      }
      out << '\n';
    }
  });
}

void CheckCloud(const SurfaceCloud& cloud, const std::filesystem::path& path) {
  if (cloud.normals.cols() != 0 && cloud.normals.cols() != cloud.points.cols()) {
    throw InputError(fmt::format("{}: cloud has {} points but {} normals", path.string(), cloud.points.cols(),
                                 cloud.normals.cols()));
  }
}

}  // namespace

SurfaceCloud ReadCloud(const std::filesystem::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") return internal::ReadCloudPcd(path);
  if (ext == ".ply") return internal::ReadCloudPly(path);
  if (ext == ".csv") return ReadCloudCsv(path);
  throw InputError(fmt::format("{}: unknown cloud extension '{}', expected .pcd, .ply or .csv", path.string(), ext));
}

void WriteCloud(const std::filesystem::path& path, const SurfaceCloud& cloud) {
  CheckCloud(cloud, path);
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") return internal::WriteCloudPcd(path, cloud);
  if (ext == ".ply") return internal::WriteCloudPly(path, cloud);
  if (ext == ".csv") return WriteCloudCsv(path, cloud);
  throw InputError(fmt::format("{}: unknown cloud extension '{}', expected .pcd, .ply or .csv", path.string(), ext));
}

}  // namespace glide
