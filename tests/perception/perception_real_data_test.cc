// Perception on real captures from GLIDE_REAL_DATA (skipped by name where it is unset).
// No ground truth: the tests check what holds without it (plane found and holding a large
// share, clusters above it, normals toward the sensor, cluster counts, determinism).

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "perception/perception.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

// Share of output normals pointing toward the viewpoint (the origin for sensor-frame clouds).
double TowardViewpoint(const SurfaceCloud& cloud, const Eigen::Vector3d& viewpoint) {
  long long toward = 0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    toward += cloud.normals.col(i).dot(viewpoint - cloud.points.col(i)) > 0.0;
  }
  return static_cast<double>(toward) / static_cast<double>(cloud.size());
}

void ExpectClustersAbove(const PerceptionResult& r, double plane_distance) {
  for (const auto& c : r.clusters) {
    EXPECT_GT(c.min_height, plane_distance - 1e-6);
    EXPECT_GT(c.max_height, c.min_height);
  }
}

TEST(PerceiveRealData, MugSceneOrganizedCloud) {
  GLIDE_REQUIRE_REAL_DATA();
  const SurfaceCloud cloud = ReadCloud(test::RealDataFile("pcl_table_scene_mug_stereo_textured.pcd"));
  ASSERT_TRUE(cloud.organized());
  const PerceptionOptions options;
  const PerceptionResult r = PerceiveCloud(cloud, options);
  ASSERT_TRUE(r.table.has_value());
  EXPECT_GT(r.table->inlier_fraction, 0.4);
  EXPECT_GT(r.table->offset, 0.0);  // the sensor (origin) is on the positive side
  ASSERT_GE(r.clusters.size(), 1u);
  EXPECT_LE(r.clusters.size(), 6u);
  ExpectClustersAbove(r, options.plane_distance);
  // The mug is ~10 cm tall.
  EXPECT_GT(r.clusters[static_cast<std::size_t>(r.selected_cluster)].max_height, 0.05);
  EXPECT_LT(r.clusters[static_cast<std::size_t>(r.selected_cluster)].max_height, 0.25);
  EXPECT_GT(TowardViewpoint(r.cloud, Eigen::Vector3d::Zero()), 0.999);
  EXPECT_GT(r.cloud.size(), 300);
}

TEST(PerceiveRealData, MilkCartonSceneHasThreeObjects) {
  GLIDE_REQUIRE_REAL_DATA();
  const SurfaceCloud cloud = ReadCloud(test::RealDataFile("pcl_milk_cartoon_all_small_clorox.pcd"));
  ASSERT_TRUE(cloud.organized());
  const PerceptionOptions options;
  const PerceptionResult r = PerceiveCloud(cloud, options);
  ASSERT_TRUE(r.table.has_value());
  EXPECT_GT(r.table->inlier_fraction, 0.3);
  ExpectClustersAbove(r, options.plane_distance);
  // Three objects stand on the table in front of the sensor; the rest is clutter far behind
  // them or fragments. The three largest clusters are the objects: each is large, taller than
  // 15 cm, stands on the table (starts within 2 cm of it) and lies within 1 m of the sensor.
  ASSERT_GE(r.clusters.size(), 3u);
  for (std::size_t c = 0; c < 3; ++c) {
    EXPECT_GT(r.clusters[c].points, 5000) << c;
    EXPECT_GT(r.clusters[c].max_height, 0.15) << c;
    EXPECT_LT(r.clusters[c].min_height, 0.02) << c;
    EXPECT_LT(r.clusters[c].centroid.norm(), 1.0) << c;
  }
  EXPECT_GT(TowardViewpoint(r.cloud, Eigen::Vector3d::Zero()), 0.999);
}

TEST(PerceiveRealData, RosIndustrialTableUnorganizedZUp) {
  GLIDE_REQUIRE_REAL_DATA();
  const SurfaceCloud cloud = ReadCloud(test::RealDataFile("rosind_training_table.pcd"));
  ASSERT_FALSE(cloud.organized());
  const PerceptionOptions options;
  const PerceptionResult r = PerceiveCloud(cloud, options);
  ASSERT_TRUE(r.table.has_value());
  EXPECT_GT(r.table->normal.z(), 0.95);  // z-up cloud, objects above
  EXPECT_GT(r.table->inlier_fraction, 0.3);
  ExpectClustersAbove(r, options.plane_distance);
  EXPECT_GE(r.clusters.size(), 2u);
  EXPECT_LE(r.clusters.size(), 12u);
  // Normals point away from the table on top faces: most output normals have n.z >= 0.
  long long up = 0;
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) up += r.cloud.normals(2, i) > -0.05;
  EXPECT_GT(static_cast<double>(up) / static_cast<double>(r.cloud.size()), 0.95);
}

// Writes a capture folder from a real qHD Kinect V2 frame and its intrinsics file
// ("W H" then the 3x3 K, row-major).
std::filesystem::path MineCapture(const test::TempDir& dir, const std::string& frame) {
  std::ifstream in(test::RealDataFile("kinect2_qhd_mine_intrinsic.txt"));
  CameraIntrinsics camera;
  double k[9];
  in >> camera.width >> camera.height;
  for (double& v : k) in >> v;
  EXPECT_TRUE(in) << "cannot parse kinect2_qhd_mine_intrinsic.txt";
  camera.fx = k[0];
  camera.cx = k[2];
  camera.fy = k[4];
  camera.cy = k[5];
  const auto folder = dir / frame;
  std::filesystem::create_directories(folder);
  WriteCameraJson(folder / "camera.json", camera);
  std::filesystem::copy_file(test::RealDataFile(frame), folder / "depth.png");
  return folder;
}

TEST(PerceiveRealData, KinectMineFrameGivesTheSameOutcomeEveryTime) {
  GLIDE_REQUIRE_REAL_DATA();
  test::TempDir dir;
  for (const std::string frame : {"kinect2_qhd_mine_data-0000-depth.png"}) {
    const Capture capture = ReadCapture(MineCapture(dir, frame));
    std::string outcome[2];
    for (auto& o : outcome) {
      try {
        const PerceptionResult r = PerceiveCapture(capture, PerceptionOptions{});
        ASSERT_GT(r.cloud.size(), 0);
        EXPECT_GT(TowardViewpoint(r.cloud, Eigen::Vector3d::Zero()), 0.999);
        o = "points " + std::to_string(r.cloud.size()) + " clusters " + std::to_string(r.clusters.size());
      } catch (const InputError& e) {
        o = std::string("error: ") + e.what();
        EXPECT_NE(o.find(frame.substr(0, 10)), std::string::npos) << "the error names the capture: " << o;
      }
    }
    EXPECT_EQ(outcome[0], outcome[1]) << frame;
    std::cout << frame << ": " << outcome[0] << "\n";
    // A rock tunnel has no table: the largest plane holds a minority of the frame away from its
    // bottom, so nothing is removed as one.
    const PerceptionResult seen = PerceiveCapture(capture, PerceptionOptions{});
    EXPECT_FALSE(seen.table.has_value()) << frame << ": a plane of " << seen.table->inlier_fraction * 100.0
                                         << "% was taken for a table";
    // No table in a rock tunnel: without the plane search the largest surface patch comes out.
    PerceptionOptions no_table;
    no_table.remove_table = false;
    no_table.voxel_size = 0.02;  // the tunnel spans metres: a coarse grid keeps the test short
    const PerceptionResult r = PerceiveCapture(capture, no_table);
    EXPECT_GT(r.cloud.size(), 1000) << frame;
    EXPECT_GT(TowardViewpoint(r.cloud, Eigen::Vector3d::Zero()), 0.999) << frame;
  }
}

}  // namespace
}  // namespace glide
