// Reading PLY files: glide's reader (io/ply.cc) against PCL's pcl::PLYReader and, as the
// floor, a plain read of the same bytes (fopen + fread into a buffer sized once). Each
// reports bytes_per_second over the file's size, so the rows compare as MB/s.
//
// Files: a 1,000,000-point cloud with normals (x y z nx ny nz, float) and a 100,352-triangle
// mesh (a 225 x 225 vertex grid), each as ascii and binary_little_endian, written once per
// run into the temporary folder.

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <pcl/PolygonMesh.h>
#include <pcl/console/print.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "io/formats.h"

namespace {

enum Kind { kCloudAscii, kCloudBinary, kMeshAscii, kMeshBinary };

glide::SurfaceCloud Cloud() {
  constexpr int kPoints = 1'000'000;
  glide::SurfaceCloud cloud;
  cloud.points.resize(3, kPoints);
  cloud.normals.resize(3, kPoints);
  for (int i = 0; i < kPoints; ++i) {
    const double u = (i % 1000) * 1e-3, v = (i / 1000) * 1e-3;
    cloud.points.col(i) << u, v, 0.05 * std::sin(6.0 * u) * std::cos(4.0 * v);
    cloud.normals.col(i) = Eigen::Vector3d(-0.3 * std::cos(6.0 * u), 0.2 * std::sin(4.0 * v), 1.0).normalized();
  }
  cloud.width = kPoints;
  cloud.height = 1;
  return cloud;
}

glide::TriangleMesh Mesh() {
  constexpr int kSide = 225;  // 2 * 224^2 = 100,352 triangles
  glide::TriangleMesh mesh;
  mesh.vertices.resize(3, kSide * kSide);
  for (int i = 0; i < kSide * kSide; ++i) {
    const double u = (i % kSide) * 1e-3, v = (i / kSide) * 1e-3;
    mesh.vertices.col(i) << u, v, 0.01 * std::sin(20.0 * u);
  }
  mesh.triangles.resize(3, 2 * (kSide - 1) * (kSide - 1));
  int t = 0;
  for (int r = 0; r + 1 < kSide; ++r) {
    for (int c = 0; c + 1 < kSide; ++c) {
      const int a = r * kSide + c;
      mesh.triangles.col(t++) << a, a + 1, a + kSide;
      mesh.triangles.col(t++) << a + 1, a + kSide + 1, a + kSide;
    }
  }
  return mesh;
}

// The same content as glide's binary writer, in ascii (floats as the binary file holds them).
void WriteAsciiPly(const std::filesystem::path& path, const Eigen::Matrix3Xd& vertices,
                   const Eigen::Matrix3Xd* normals, const Eigen::Matrix3Xi* triangles) {
  std::string text = fmt::format("ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n"
                                 "property float z\n",
                                 vertices.cols());
  if (normals) text += "property float nx\nproperty float ny\nproperty float nz\n";
  if (triangles) text += fmt::format("element face {}\nproperty list uchar int vertex_indices\n", triangles->cols());
  text += "end_header\n";
  auto out = std::back_inserter(text);
  for (Eigen::Index i = 0; i < vertices.cols(); ++i) {
    const auto p = vertices.col(i).cast<float>();
    fmt::format_to(out, "{} {} {}", p.x(), p.y(), p.z());
    if (normals) {
      const auto n = normals->col(i).cast<float>();
      fmt::format_to(out, " {} {} {}", n.x(), n.y(), n.z());
    }
    text += '\n';
  }
  if (triangles) {
    for (Eigen::Index i = 0; i < triangles->cols(); ++i) {
      fmt::format_to(out, "3 {} {} {}\n", (*triangles)(0, i), (*triangles)(1, i), (*triangles)(2, i));
    }
  }
  std::ofstream(path, std::ios::binary) << text;
}

const std::filesystem::path& File(Kind kind) {
  static const std::vector<std::filesystem::path> files = [] {
    const auto folder = std::filesystem::temp_directory_path() / "glide_ply_bench";
    std::filesystem::create_directories(folder);
    std::vector<std::filesystem::path> paths = {folder / "cloud_ascii.ply", folder / "cloud_binary.ply",
                                                folder / "mesh_ascii.ply", folder / "mesh_binary.ply"};
    const glide::SurfaceCloud cloud = Cloud();
    const glide::TriangleMesh mesh = Mesh();
    WriteAsciiPly(paths[kCloudAscii], cloud.points, &cloud.normals, nullptr);
    glide::WriteCloud(paths[kCloudBinary], cloud);
    WriteAsciiPly(paths[kMeshAscii], mesh.vertices, nullptr, &mesh.triangles);
    glide::WriteMeshPly(paths[kMeshBinary], mesh);
    return paths;
  }();
  return files[static_cast<std::size_t>(kind)];
}

// bytes_per_second over the file size, and the file as the label.
void ReportFile(benchmark::State& state, Kind kind) {
  const auto& path = File(kind);
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(std::filesystem::file_size(path)));
  state.SetLabel(fmt::format("{} ({:.1f} MB)", path.filename().string(), std::filesystem::file_size(path) / 1e6));
}

void BM_PlyReadGlide(benchmark::State& state) {
  const auto kind = static_cast<Kind>(state.range(0));
  const auto& path = File(kind);
  for (auto _ : state) {
    if (kind == kCloudAscii || kind == kCloudBinary) {
      benchmark::DoNotOptimize(glide::ReadCloud(path));
    } else {
      benchmark::DoNotOptimize(glide::ReadMeshPly(path));
    }
  }
  ReportFile(state, kind);
}

void BM_PlyReadPcl(benchmark::State& state) {
  // PointNormal has a curvature field the files lack: PCL warns on every read.
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  const auto kind = static_cast<Kind>(state.range(0));
  const auto& path = File(kind);
  for (auto _ : state) {
    if (kind == kCloudAscii || kind == kCloudBinary) {
      pcl::PointCloud<pcl::PointNormal> cloud;
      if (pcl::io::loadPLYFile(path.string(), cloud) != 0) state.SkipWithError("PCL could not read the file");
      benchmark::DoNotOptimize(cloud.data());
    } else {
      pcl::PolygonMesh mesh;
      if (pcl::io::loadPLYFile(path.string(), mesh) != 0) state.SkipWithError("PCL could not read the file");
      benchmark::DoNotOptimize(mesh.polygons.data());
    }
  }
  ReportFile(state, kind);
}

void BM_PlyReadPlainBytes(benchmark::State& state) {
  const auto kind = static_cast<Kind>(state.range(0));
  const auto& path = File(kind);
  std::vector<char> buffer(std::filesystem::file_size(path));
  for (auto _ : state) {
    std::FILE* file = std::fopen(path.c_str(), "rb");
    const std::size_t read = std::fread(buffer.data(), 1, buffer.size(), file);
    std::fclose(file);
    if (read != buffer.size()) state.SkipWithError("short read");
    benchmark::DoNotOptimize(buffer.data());
  }
  ReportFile(state, kind);
}

// Arg: 0 cloud ascii, 1 cloud binary, 2 mesh ascii, 3 mesh binary.
BENCHMARK(BM_PlyReadGlide)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlyReadPcl)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlyReadPlainBytes)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);

}  // namespace
