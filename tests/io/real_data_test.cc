// Real captured data that nobody on the team made (GLIDE_REAL_DATA; see its SOURCES.md).

#include <gtest/gtest.h>

#include <fstream>

#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

TEST(RealData, CameraImportOfIaiKinect2Calibration) {
  GLIDE_REQUIRE_REAL_DATA();
  test::TempDir dir;
  const auto out = dir / "camera.json";
  const auto result = test::RunGlide(
      {"camera", "import", "--ir", test::RealDataFile("kinect2_iai_196605135147_calib_ir.yaml").string(), "--depth",
       test::RealDataFile("kinect2_iai_196605135147_calib_depth.yaml").string(), "--out", out.string()});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const CameraIntrinsics camera = ReadCameraJson(out);
  EXPECT_EQ(camera.width, 512);
  EXPECT_EQ(camera.height, 424);
  EXPECT_NEAR(camera.fx, 366.94757270064110, 1e-9);
  EXPECT_NEAR(camera.fy, 364.79117165721783, 1e-9);
  EXPECT_NEAR(camera.cx, 242.98551682775121, 1e-9);
  EXPECT_NEAR(camera.cy, 207.69853575457685, 1e-9);
  ASSERT_TRUE(camera.distortion.has_value());
  const std::array<double, 5> expected = {0.096558110377123016, -0.28298244017989416, 0.00015889951609432634,
                                          -0.00050751483524871712, 0.10523948765859192};
  for (std::size_t i = 0; i < 5; ++i) EXPECT_NEAR((*camera.distortion)[i], expected[i], 1e-15) << i;
  EXPECT_NEAR(camera.depth_offset_m, -0.013354238655403018, 1e-15);
  // The real distortion undistorts and re-projects consistently over the whole frame.
  for (double u : {0.0, 100.0, 255.5, 511.0}) {
    for (double v : {0.0, 211.5, 423.0}) {
      const Eigen::Vector2d uv = ProjectPoint(camera, PixelRay(camera, u, v));
      EXPECT_NEAR(uv.x(), u, 1e-6);
      EXPECT_NEAR(uv.y(), v, 1e-6);
    }
  }
}

// kinect2_qhd_mine_intrinsic.txt: "<width> <height>" then the rows of K.
CameraIntrinsics ReadQhdIntrinsics(const std::filesystem::path& path) {
  std::ifstream in(path);
  CameraIntrinsics camera;
  double K[9];
  in >> camera.width >> camera.height;
  for (double& k : K) in >> k;
  EXPECT_TRUE(in) << path;
  camera.fx = K[0];
  camera.cx = K[2];
  camera.fy = K[4];
  camera.cy = K[5];
  return camera;
}

TEST(RealData, KinectV2QhdDepthFramesLoadAsCaptures) {
  GLIDE_REQUIRE_REAL_DATA();
  const CameraIntrinsics camera = ReadQhdIntrinsics(test::RealDataFile("kinect2_qhd_mine_intrinsic.txt"));
  EXPECT_EQ(camera.width, 960);
  EXPECT_NEAR(camera.fx, 519.226, 1e-9);
  // SOURCES.md: zero pixels and depth range of each frame.
  const struct {
    const char* file;
    int zeros;
    int min_mm, max_mm;
  } frames[] = {{"kinect2_qhd_mine_data-0000-depth.png", 168001, 645, 9728},
                {"kinect2_qhd_mine_data-0002-depth.png", 139036, 1039, 7996}};
  for (const auto& frame : frames) {
    test::TempDir dir;
    std::filesystem::copy_file(test::RealDataFile(frame.file), dir / "depth.png");
    WriteCameraJson(dir / "camera.json", camera);
    const Capture capture = ReadCapture(dir.path());
    EXPECT_EQ(capture.frames[0].width, 960);
    EXPECT_EQ(capture.frames[0].height, 540);
    const Eigen::Matrix3Xd points = BackProjectDepth(capture.frames[0], capture.camera);
    int finite = 0;
    double z_min = 1e9, z_max = 0.0;
    for (Eigen::Index i = 0; i < points.cols(); ++i) {
      if (!points.col(i).allFinite()) continue;
      ++finite;
      z_min = std::min(z_min, points(2, i));
      z_max = std::max(z_max, points(2, i));
    }
    EXPECT_EQ(finite, 960 * 540 - frame.zeros) << frame.file;
    EXPECT_NEAR(z_min, frame.min_mm * 1e-3, 1e-9) << frame.file;
    EXPECT_NEAR(z_max, frame.max_mm * 1e-3, 1e-9) << frame.file;
  }
}

int CountFinite(const SurfaceCloud& cloud) {
  int n = 0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) n += cloud.points.col(i).allFinite() ? 1 : 0;
  return n;
}

TEST(RealData, OrganizedPclCloudsLoad) {
  GLIDE_REQUIRE_REAL_DATA();
  const struct {
    const char* file;
    int finite;
    double z_lo, z_hi;
  } clouds[] = {{"pcl_table_scene_mug_stereo_textured.pcd", 209280, 0.69, 2.59},
                {"pcl_milk_cartoon_all_small_clorox.pcd", 241407, 0.50, 2.06}};
  for (const auto& c : clouds) {
    const SurfaceCloud cloud = ReadCloud(test::RealDataFile(c.file));
    EXPECT_TRUE(cloud.organized()) << c.file;
    EXPECT_EQ(cloud.width, 640) << c.file;
    EXPECT_EQ(cloud.height, 480) << c.file;
    EXPECT_EQ(cloud.size(), 640 * 480) << c.file;
    EXPECT_FALSE(cloud.has_normals()) << c.file;
    EXPECT_EQ(CountFinite(cloud), c.finite) << c.file;
    double z_min = 1e9, z_max = -1e9;
    for (Eigen::Index i = 0; i < cloud.size(); ++i) {
      if (!cloud.points.col(i).allFinite()) continue;
      z_min = std::min(z_min, cloud.points(2, i));
      z_max = std::max(z_max, cloud.points(2, i));
    }
    EXPECT_NEAR(z_min, c.z_lo, 0.01) << c.file;
    EXPECT_NEAR(z_max, c.z_hi, 0.01) << c.file;
  }
}

TEST(RealData, UnorganizedTableCloudLoadsAndRoundTrips) {
  GLIDE_REQUIRE_REAL_DATA();
  const SurfaceCloud cloud = ReadCloud(test::RealDataFile("rosind_training_table.pcd"));
  EXPECT_FALSE(cloud.organized());
  EXPECT_EQ(cloud.size(), 23239);
  EXPECT_EQ(CountFinite(cloud), 23239);
  test::TempDir dir;
  WriteCloud(dir / "table.pcd", cloud);
  const SurfaceCloud back = ReadCloud(dir / "table.pcd");
  EXPECT_EQ(back.points, cloud.points);  // float32 both times: exact
}

TEST(RealData, ScannedMeshesLoad) {
  GLIDE_REQUIRE_REAL_DATA();
  const TriangleMesh part = ReadMeshPly(test::RealDataFile("rosind_training_snp_part_scan.ply"));
  EXPECT_EQ(part.vertices.cols(), 3627);
  EXPECT_EQ(part.triangles.cols(), 7052);
  EXPECT_NEAR(part.vertices.row(0).minCoeff(), 0.568, 0.001);
  EXPECT_NEAR(part.vertices.row(2).maxCoeff(), 0.227, 0.001);
  const TriangleMesh bunny = ReadMeshPly(test::RealDataFile("stanford_bunny_bun_zipper.ply"));
  EXPECT_EQ(bunny.vertices.cols(), 35947);
  EXPECT_EQ(bunny.triangles.cols(), 69451);
  const Eigen::Vector3d extent = bunny.vertices.rowwise().maxCoeff() - bunny.vertices.rowwise().minCoeff();
  EXPECT_NEAR(extent.x(), 0.156, 0.002);
  // A single range scan has no faces: it reads as a cloud, not as a mesh.
  const auto scan = test::RealDataFile("stanford_bunny_bun000.ply");
  EXPECT_THROW(ReadMeshPly(scan), InputError);
  EXPECT_EQ(ReadCloud(scan).size(), 40256);
}

}  // namespace
}  // namespace glide
