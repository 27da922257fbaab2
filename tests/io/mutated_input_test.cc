// Seeded mutations of small valid files: every reader either reads them or throws a glide
// error; nothing else escapes (no crash, no std::bad_alloc, no third-party exception).

#include <gtest/gtest.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <functional>
#include <random>
#include <string>

#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

std::string Mutate(const std::string& bytes, std::mt19937& rng) {
  std::string out = bytes;
  std::uniform_int_distribution<int> kind(0, 3);
  const int k = kind(rng);
  if (out.empty()) return out;
  std::uniform_int_distribution<std::size_t> at(0, out.size() - 1);
  if (k == 0) {
    out.resize(at(rng));  // truncate
  } else if (k == 1) {
    for (int i = 0; i < 4; ++i) out[at(rng)] = static_cast<char>(rng() & 0xFF);  // flip bytes
  } else if (k == 2) {
    out[at(rng)] = "0123456789-.e \n"[rng() % 15];  // plausible text edits (headers, counts)
  } else {
    const std::size_t p = at(rng);
    out.insert(p, std::string(1 + rng() % 8, "9\n "[rng() % 3]));
  }
  return out;
}

void Survives(const std::filesystem::path& path, const std::string& original, const std::function<void()>& read,
              int rounds) {
  std::mt19937 rng(12345);
  for (int i = 0; i < rounds; ++i) {
    test::WriteText(path, Mutate(original, rng));
    try {
      read();
    } catch (const Error&) {
      // expected for most mutations
    } catch (const std::exception& e) {
      ADD_FAILURE() << path.filename() << " mutation " << i << ": non-glide exception: " << e.what();
      return;
    }
  }
}

TEST(MutatedInput, ReadersThrowOnlyGlideErrors) {
  test::TempDir dir;
  constexpr int kRounds = 60;

  TriangleMesh mesh;
  mesh.vertices = Eigen::Matrix3Xd::Random(3, 6);
  mesh.triangles.resize(3, 4);
  mesh.triangles << 0, 1, 2, 3, 1, 2, 3, 4, 2, 3, 4, 5;
  WriteMeshPly(dir / "m.ply", mesh);
  const std::string binary_ply = test::ReadText(dir / "m.ply");
  Survives(
      dir / "m.ply", binary_ply, [&] { ReadMeshPly(dir / "m.ply"); }, kRounds);
  const std::string ascii_ply =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
      "3 0 1 2\n3 0 2 3\n";
  Survives(
      dir / "a.ply", ascii_ply, [&] { ReadMeshPly(dir / "a.ply"); }, kRounds);
  Survives(
      dir / "c.ply", ascii_ply, [&] { ReadCloud(dir / "c.ply"); }, kRounds);

  SurfaceCloud cloud;
  cloud.width = 4;
  cloud.height = 3;
  cloud.points = Eigen::Matrix3Xd::Random(3, 12);
  cloud.normals = Eigen::Matrix3Xd::Random(3, 12);
  WriteCloud(dir / "b.pcd", cloud);
  Survives(
      dir / "b.pcd", test::ReadText(dir / "b.pcd"), [&] { ReadCloud(dir / "b.pcd"); }, kRounds);
  pcl::PointCloud<pcl::PointXYZ> source;
  for (int i = 0; i < 40; ++i) source.push_back(pcl::PointXYZ(0.1f * i, 0.2f, 1.0f));
  pcl::io::savePCDFileBinaryCompressed((dir / "z.pcd").string(), source);
  Survives(
      dir / "z.pcd", test::ReadText(dir / "z.pcd"), [&] { ReadCloud(dir / "z.pcd"); }, kRounds);
  pcl::io::savePCDFileASCII((dir / "t.pcd").string(), source);
  Survives(
      dir / "t.pcd", test::ReadText(dir / "t.pcd"), [&] { ReadCloud(dir / "t.pcd"); }, kRounds);

  DepthImage depth;
  depth.width = 20;
  depth.height = 10;
  for (int i = 0; i < 200; ++i) depth.data.push_back(static_cast<std::uint16_t>(i * 300));
  WriteDepthPng(dir / "d.png", depth);
  Survives(
      dir / "d.png", test::ReadText(dir / "d.png"), [&] { ReadDepthPng(dir / "d.png"); }, kRounds);

  const std::string contacts = "t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,6\n0.1,1,2,3,4,5,6\n";
  Survives(
      dir / "k.csv", contacts, [&] { ReadContactsCsv(dir / "k.csv"); }, kRounds);
  const std::string camera = R"({"width": 20, "height": 10, "fx": 10, "fy": 11, "cx": 9.5, "cy": 4.5,)"
                             R"( "distortion": [0.1, 0.01, 0, 0, 0], "depth_offset_m": -0.01})";
  Survives(
      dir / "camera.json", camera, [&] { ReadCameraJson(dir / "camera.json"); }, kRounds);
  const std::string extrinsics = R"({"T_base_camera": [1, 0, 0, 0.1, 0, 1, 0, 0.2, 0, 0, 1, 0.3, 0, 0, 0, 1]})";
  Survives(
      dir / "e.json", extrinsics, [&] { ReadExtrinsicsJson(dir / "e.json"); }, kRounds);
}

}  // namespace
}  // namespace glide
