// `glide perceive`: capture folder, organized cloud file and contacts in; exit codes and
// one-line errors on bad input; options from --config.

#include <fstream>

#include <gtest/gtest.h>

#include "io/capture.h"
#include "io/formats.h"
#include "tests/perception/perception_fixtures.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

std::filesystem::path WriteBoxCapture(const test::TempDir& dir, bool zero_depth = false) {
  Capture capture = test::RenderBoxCapture(test::BoxOnTable{}, test::LookDown(0.8, 0.3), 0.001, 17);
  if (zero_depth) std::fill(capture.frames[0].data.begin(), capture.frames[0].data.end(), 0);
  const auto folder = dir / (zero_depth ? "zero" : "box");
  std::filesystem::create_directories(folder);
  WriteDepthPng(folder / "depth.png", capture.frames[0]);
  WriteCameraJson(folder / "camera.json", capture.camera);
  WriteExtrinsicsJson(folder / "extrinsics.json", *capture.T_base_camera);
  return folder;
}

bool OneLine(const std::string& err) {
  return !err.empty() && err.find('\n') == err.size() - 1;
}

TEST(PerceiveCli, CaptureFolderToPly) {
  test::TempDir dir;
  const auto out = dir / "surface.ply";
  const auto r = test::RunGlide({"perceive", WriteBoxCapture(dir).string(), "--out", out.string(), "--quiet"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const SurfaceCloud cloud = ReadCloud(out);
  ASSERT_TRUE(cloud.has_normals());
  EXPECT_GT(cloud.size(), 300);
  for (Eigen::Index i = 0; i < cloud.size(); ++i) EXPECT_GT(cloud.points(2, i), 0.003);  // no table point
}

TEST(PerceiveCli, OrganizedCloudFileAndVoxelFlag) {
  test::TempDir dir;
  const Capture capture = test::RenderBoxCapture(test::BoxOnTable{}, test::LookDown(0.8, 0.3), 0.001, 19);
  const auto pcd = dir / "organized.pcd";
  WriteCloud(pcd, test::ToOrganizedCameraCloud(capture));
  // (--config FILE with `voxel-size: 0.008` was meant to be tested here too; it has no effect
  // on subcommands at present, see the perception report.)
  const auto coarse = dir / "coarse.csv";
  const auto fine = dir / "fine.csv";
  auto r = test::RunGlide({"perceive", pcd.string(), "--out", coarse.string(), "--voxel-size", "0.008", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::RunGlide({"perceive", pcd.string(), "--out", fine.string(), "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto n_coarse = ReadCloud(coarse).size();
  const auto n_fine = ReadCloud(fine).size();
  EXPECT_GT(n_coarse, 50);
  EXPECT_LT(2 * n_coarse, n_fine);  // 8 mm voxels: about a quarter of the 4 mm points
}

TEST(PerceiveCli, ContactsCsv) {
  test::TempDir dir;
  std::vector<ContactSample> contacts;
  for (int k = 0; k < 50; ++k) {
    ContactSample s;
    s.t = 0.01 * k;
    s.p_base_tool = Eigen::Vector3d(0.001 * k, 0.0, 0.105);
    s.f_surface = Eigen::Vector3d(0.0, 0.0, k < 10 ? 1.0 : 8.0);
    contacts.push_back(s);
  }
  const auto csv = dir / "contacts.csv";
  WriteContactsCsv(csv, contacts);
  const auto out = dir / "points.csv";
  auto r = test::RunGlide({"perceive", csv.string(), "--out", out.string(), "--tool-radius", "0.005", "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const SurfaceCloud cloud = ReadCloud(out);
  ASSERT_EQ(cloud.size(), 40);
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    EXPECT_NEAR(cloud.points(2, i), 0.100, 1e-9);
    EXPECT_NEAR(cloud.normals(2, i), 1.0, 1e-9);
  }
  // No row in contact at a 10 N threshold.
  r = test::RunGlide({"perceive", csv.string(), "--out", (dir / "none.csv").string(), "--force-threshold", "10"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_TRUE(OneLine(r.err.substr(r.err.rfind("glide: error")))) << r.err;
  EXPECT_NE(r.err.find("in contact"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "none.csv"));
}

TEST(PerceiveCli, BadInputExitsTwoWithOneLine) {
  test::TempDir dir;
  const auto zero = WriteBoxCapture(dir, true);
  auto r = test::RunGlide({"perceive", zero.string(), "--out", (dir / "x.ply").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no valid reading"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.ply"));
  r = test::RunGlide({"perceive", WriteBoxCapture(dir).string(), "--out", (dir / "x.txt").string()});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("x.txt"), std::string::npos) << r.err;
  r = test::RunGlide({"perceive", (dir / "missing").string(), "--out", (dir / "x.ply").string()});
  EXPECT_EQ(r.exit_code, 2);
  r = test::RunGlide({"perceive", zero.string(), "--out", (dir / "x.ply").string(), "--voxel-size", "-1"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("voxel_size"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace glide
