// Perception on hand-made fixtures: a box on a table (depth frame and organized cloud),
// an unorganized table-top cloud, contacts on a sphere, and bad input.

#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "io/error.h"
#include "perception/perception.h"
#include "tests/perception/perception_fixtures.h"

namespace glide {
namespace {

using test::BoxOnTable;
using test::BoxSurfaceDistance;
using test::LookDown;
using test::RenderBoxCapture;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

long long StageKept(const PerceptionResult& r, const std::string& name) {
  for (const auto& s : r.stages) {
    if (s.stage == name) return s.kept;
  }
  return -1;
}

TEST(PerceiveCapture, BoxOnTableKeepsOnlyTheBoxWithOutwardNormals) {
  const BoxOnTable scene;
  const Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.35), 0.001, 7);
  const PerceptionResult r = PerceiveCapture(capture, PerceptionOptions{});
  ASSERT_GT(r.cloud.size(), 300);
  ASSERT_TRUE(r.cloud.has_normals());
  ASSERT_TRUE(r.table.has_value());
  EXPECT_LT(AngleDeg(r.table->normal, Eigen::Vector3d::UnitZ()), 1.0);
  EXPECT_NEAR(r.table->offset, 0.0, 0.003);
  EXPECT_GT(r.table->inlier_fraction, 0.5);
  int near_box = 0;
  int top_good = 0;
  int top = 0;
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    const Eigen::Vector3d p = r.cloud.points.col(i);
    EXPECT_GT(p.z(), 0.003) << "a table point is left at " << p.transpose();
    if (BoxSurfaceDistance(p, scene.box_min, scene.box_max) < 0.003) ++near_box;
    // The top face away from its folds (within ~2 cm of them the windows are one-sided).
    const double inset = 0.02;
    if (p.z() > scene.box_max.z() - 0.003 && p.x() > scene.box_min.x() + inset && p.x() < scene.box_max.x() - inset &&
        p.y() > scene.box_min.y() + inset && p.y() < scene.box_max.y() - inset) {
      ++top;
      if (AngleDeg(r.cloud.normals.col(i), Eigen::Vector3d::UnitZ()) < 5.0) ++top_good;
    }
  }
  EXPECT_GE(near_box, 0.95 * r.cloud.size());
  ASSERT_GT(top, 50);
  EXPECT_GE(top_good, 0.95 * top);
  // Every stage is recorded, each keeping no more than the one before.
  ASSERT_GE(r.stages.size(), 7u);
  EXPECT_EQ(r.stages.front().stage, "depth_valid");
  for (std::size_t s = 1; s < r.stages.size(); ++s) EXPECT_LE(r.stages[s].kept, r.stages[s - 1].kept) << r.stages[s].stage;
  EXPECT_EQ(r.stages.back().kept, r.cloud.size());
}

TEST(PerceiveCapture, TopFaceHasNoHolesLargerThanThreeVoxels) {
  const BoxOnTable scene;
  PerceptionOptions options;
  const Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.001, 11);
  const PerceptionResult r = PerceiveCapture(capture, options);
  // A hole wider than 3 voxels would leave some point of the face farther than 1.5 voxels
  // from every output point: probe the face on a 1 mm grid, inset by one voxel and by the
  // rim that is not output (rim_px pixels at the face's depth).
  const double s = options.voxel_size;
  const double inset = s + options.rim_px * (0.8 - scene.box_max.z()) / capture.camera.fx;
  double worst = 0.0;
  for (double x = scene.box_min.x() + inset; x <= scene.box_max.x() - inset; x += 0.001) {
    for (double y = scene.box_min.y() + inset; y <= scene.box_max.y() - inset; y += 0.001) {
      const Eigen::Vector3d probe(x, y, scene.box_max.z());
      double nearest = 1e9;
      for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
        nearest = std::min(nearest, (Eigen::Vector3d(r.cloud.points.col(i)) - probe).squaredNorm());
      }
      worst = std::max(worst, std::sqrt(nearest));
    }
  }
  EXPECT_LT(worst, 1.5 * s);
}

TEST(PerceiveCapture, SeedPicksTheNearestOfTwoObjects) {
  // Two boxes: render each into one frame by keeping the nearer depth per pixel.
  BoxOnTable big;
  BoxOnTable small;
  small.box_min = {0.15, 0.10, 0.0};
  small.box_max = {0.21, 0.16, 0.04};
  const auto T = LookDown(0.8, 0.2);
  Capture a = RenderBoxCapture(big, T, 0.0005, 3);
  const Capture b = RenderBoxCapture(small, T, 0.0005, 3);
  for (std::size_t i = 0; i < a.frames[0].data.size(); ++i) a.frames[0].data[i] = std::min(a.frames[0].data[i], b.frames[0].data[i]);
  PerceptionOptions options;
  const PerceptionResult largest = PerceiveCapture(a, options);
  ASSERT_GE(largest.clusters.size(), 2u);
  EXPECT_EQ(largest.selected_cluster, 0);
  EXPECT_LT(largest.cloud.points.row(0).maxCoeff(), 0.1);  // the big box
  options.seed = Eigen::Vector3d(0.18, 0.13, 0.05);
  const PerceptionResult seeded = PerceiveCapture(a, options);
  for (Eigen::Index i = 0; i < seeded.cloud.size(); ++i) {
    EXPECT_LT(BoxSurfaceDistance(seeded.cloud.points.col(i), small.box_min, small.box_max), 0.004);
  }
  for (const auto& c : seeded.clusters) EXPECT_GT(c.min_height, 0.0);
}

TEST(PerceiveCapture, RoiCropsInTheBaseFrame) {
  const BoxOnTable scene;
  const Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.0, 5);
  PerceptionOptions options;
  options.roi_min = Eigen::Vector3d(0.0, -1.0, -1.0);
  options.roi_max = Eigen::Vector3d(1.0, 1.0, 1.0);
  const PerceptionResult r = PerceiveCapture(capture, options);
  ASSERT_GT(r.cloud.size(), 50);
  EXPECT_GE(r.cloud.points.row(0).minCoeff(), -0.002);
  EXPECT_LT(StageKept(r, "roi"), StageKept(r, "edge_filter"));
}

TEST(PerceiveCapture, EdgeFilterDropsFlyingPixels) {
  const BoxOnTable scene;
  Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.0, 5);
  // Mixed pixels along the box's silhouette: halfway between box top and table.
  std::mt19937 rng(1);
  int planted = 0;
  for (int v = 1; v + 1 < capture.frames[0].height; ++v) {
    for (int u = 1; u + 1 < capture.frames[0].width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * capture.frames[0].width + u;
      const auto here = capture.frames[0].data[i];
      const auto right = capture.frames[0].data[i + 1];
      if (here > 0 && right > 0 && right - here > 30 && rng() % 2 == 0) {
        capture.frames[0].data[i] = static_cast<std::uint16_t>((here + right) / 2);
        ++planted;
      }
    }
  }
  ASSERT_GT(planted, 10);
  const PerceptionResult r = PerceiveCapture(capture, PerceptionOptions{});
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    EXPECT_LT(BoxSurfaceDistance(r.cloud.points.col(i), scene.box_min, scene.box_max), 0.003)
        << r.cloud.points.col(i).transpose();
  }
}

TEST(PerceiveCapture, NoExtrinsicsMeansCameraFrame) {
  const BoxOnTable scene;
  Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.0, 5);
  capture.T_base_camera.reset();
  const PerceptionResult r = PerceiveCapture(capture, PerceptionOptions{});
  ASSERT_GT(r.cloud.size(), 50);
  // Box top is at 0.75 m along the optical axis; normals point back to the camera (-z).
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    EXPECT_LT(r.cloud.points(2, i), 0.8 - 0.003);
    EXPECT_GT(r.cloud.normals.col(i).dot(-r.cloud.points.col(i).normalized()), 0.0);
  }
}

TEST(PerceiveCapture, AllZeroDepthIsAnInputError) {
  Capture capture = RenderBoxCapture(BoxOnTable{}, LookDown(0.8, 0.0), 0.0, 5);
  std::fill(capture.frames[0].data.begin(), capture.frames[0].data.end(), 0);
  try {
    PerceiveCapture(capture, PerceptionOptions{});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no valid reading"), std::string::npos) << e.what();
  }
}

TEST(PerceiveCapture, NoPlaneIsAnInputError) {
  // A frame of scattered depths: no plane holds 10% of it.
  Capture capture = RenderBoxCapture(BoxOnTable{}, LookDown(0.8, 0.0), 0.0, 5);
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> depth(500, 3000);
  for (auto& d : capture.frames[0].data) d = static_cast<std::uint16_t>(depth(rng));
  PerceptionOptions options;
  options.edge_jump_ratio = 0.0;
  try {
    PerceiveCapture(capture, options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no table plane"), std::string::npos) << e.what();
  }
}

TEST(PerceiveCapture, TableAloneHasNoClusterAndSaysSo) {
  BoxOnTable scene;
  scene.box_max.z() = 0.002;  // flush with the table: nothing stands on it
  const Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.0005, 5);
  try {
    PerceiveCapture(capture, PerceptionOptions{});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no cluster"), std::string::npos) << e.what();
  }
}

TEST(PerceiveCapture, BadOptionsAreRejected) {
  const Capture capture = RenderBoxCapture(BoxOnTable{}, LookDown(0.8, 0.0), 0.0, 5);
  PerceptionOptions options;
  options.voxel_size = -1.0;
  EXPECT_THROW(PerceiveCapture(capture, options), InputError);
  options = {};
  options.roi_min = Eigen::Vector3d(0, 0, 0);
  EXPECT_THROW(PerceiveCapture(capture, options), InputError);
  options = {};
  options.rim_px = -1;
  EXPECT_THROW(PerceiveCapture(capture, options), InputError);
}

// The pixels within rim_px of the workpiece's silhouette are not output (their windows are
// half empty); with rim_px = 0 they are, and the face then reaches about a pixel farther.
TEST(PerceiveCapture, RimPixelsAreNotOutputUnlessAsked) {
  const BoxOnTable scene;
  const Capture capture = RenderBoxCapture(scene, LookDown(0.8, 0.0), 0.001, 11);
  PerceptionOptions options;
  ASSERT_EQ(options.rim_px, 1);
  const PerceptionResult trimmed = PerceiveCapture(capture, options);
  options.rim_px = 0;
  const PerceptionResult full = PerceiveCapture(capture, options);
  auto kept = [](const PerceptionResult& r, const std::string& stage) {
    for (const StageCount& s : r.stages) {
      if (s.stage == stage) return s.kept;
    }
    return -1LL;
  };
  // The top face is 12 x 10 cm at 0.75 m: its rim is about 2 x (12 + 10) cm / 2 mm = 220 pixels.
  const long long dropped = kept(full, "rim_and_creases") - kept(trimmed, "rim_and_creases");
  EXPECT_GT(dropped, 150);
  EXPECT_LT(dropped, 400);
  EXPECT_LT(trimmed.cloud.size(), full.cloud.size());
  // Farthest reach of the output along x: about a pixel (2 mm) less with the rim left out.
  auto reach = [](const PerceptionResult& r) { return r.cloud.points.row(0).maxCoeff() - r.cloud.points.row(0).minCoeff(); };
  EXPECT_GT(reach(full) - reach(trimmed), 0.001);
  EXPECT_LT(reach(full) - reach(trimmed), 0.008);
}

TEST(PerceiveCloud, OrganizedCloudMatchesTheCaptureChain) {
  const BoxOnTable scene;
  const auto T = LookDown(0.8, 0.3);
  const Capture capture = RenderBoxCapture(scene, T, 0.001, 9);
  const SurfaceCloud organized = test::ToOrganizedCameraCloud(capture);
  const PerceptionResult r = PerceiveCloud(organized, PerceptionOptions{});
  ASSERT_GT(r.cloud.size(), 300);
  ASSERT_TRUE(r.table.has_value());
  const Eigen::Isometry3d T_camera_base = T.inverse();
  EXPECT_LT(AngleDeg(r.table->normal, T_camera_base.linear() * Eigen::Vector3d::UnitZ()), 1.0);
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    const Eigen::Vector3d p_base = T * Eigen::Vector3d(r.cloud.points.col(i));
    EXPECT_LT(BoxSurfaceDistance(p_base, scene.box_min, scene.box_max), 0.004);
    EXPECT_GT(r.cloud.normals.col(i).dot(-r.cloud.points.col(i)), 0.0);  // toward the sensor at the origin
  }
}

TEST(PerceiveCloud, UnorganizedTableTopNormalsPointAwayFromTheObject) {
  // A 0.6 m table with a sphere of radius 5 cm resting on it, points on a regular grid.
  SurfaceCloud cloud;
  std::vector<Eigen::Vector3d> pts;
  for (double x = -0.3; x <= 0.3; x += 0.004) {
    for (double y = -0.3; y <= 0.3; y += 0.004) {
      if (x * x + y * y > 0.05 * 0.05) pts.emplace_back(x, y, 0.0);
    }
  }
  const Eigen::Vector3d c(0.0, 0.0, 0.05);
  const double R = 0.05;
  const int n_sphere = 3000;
  for (int k = 0; k < n_sphere; ++k) {  // Fibonacci sphere, upper 90%
    const double z = 1.0 - 2.0 * (k + 0.5) / n_sphere;
    if (z < -0.8) continue;
    const double phi = k * M_PI * (3.0 - std::sqrt(5.0));
    const double rr = std::sqrt(1 - z * z);
    pts.push_back(c + R * Eigen::Vector3d(rr * std::cos(phi), rr * std::sin(phi), z));
  }
  cloud.points.resize(3, static_cast<Eigen::Index>(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i) cloud.points.col(static_cast<Eigen::Index>(i)) = pts[i];
  cloud.width = static_cast<int>(pts.size());
  PerceptionOptions options;
  options.min_plane_fraction = 0.3;
  const PerceptionResult r = PerceiveCloud(cloud, options);
  ASSERT_TRUE(r.table.has_value());
  EXPECT_LT(AngleDeg(r.table->normal, Eigen::Vector3d::UnitZ()), 1.0);
  ASSERT_EQ(r.clusters.size(), 1u);
  ASSERT_GT(r.cloud.size(), 200);
  int good = 0;
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    const Eigen::Vector3d p = r.cloud.points.col(i);
    EXPECT_NEAR((p - c).norm(), R, 0.004);
    if (AngleDeg(r.cloud.normals.col(i), p - c) < 10.0) ++good;
  }
  EXPECT_GE(good, 0.95 * r.cloud.size());
}

TEST(PerceiveContacts, SphereContactsGiveSurfacePointsAndNormals) {
  const Eigen::Vector3d c(0.4, 0.0, 0.2);
  const double R = 0.1;
  const double tool = 0.01;
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 0.3);  // [N] sensor noise
  std::vector<ContactSample> contacts;
  for (int k = 0; k < 2000; ++k) {
    const double theta = 0.6 * k / 2000.0;  // a spiral over the cap, ~1.6 mm between rows, ~4 mm between turns
    const double phi = 0.05 * k;
    const Eigen::Vector3d u(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
    ContactSample s;
    s.t = 0.01 * k;
    s.p_base_tool = c + (R + tool) * u;
    const double magnitude = (k % 10 == 0) ? 1.0 : 10.0;  // every 10th row is out of contact
    s.f_surface = magnitude * u + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    contacts.push_back(s);
  }
  PerceptionOptions options;
  options.tool_radius = tool;
  const PerceptionResult r = PerceiveContacts(contacts, options);
  EXPECT_EQ(r.cloud.size(), 1800);
  double worst_distance = 0;
  std::vector<double> angles;
  for (Eigen::Index i = 0; i < r.cloud.size(); ++i) {
    const Eigen::Vector3d p = r.cloud.points.col(i);
    worst_distance = std::max(worst_distance, std::abs((p - c).norm() - R));
    angles.push_back(AngleDeg(r.cloud.normals.col(i), p - c));
  }
  std::sort(angles.begin(), angles.end());
  // Raw force directions (0.3 N noise per axis on 10 N) are off by ~1.7 deg on average,
  // 3.3 deg at p95; smoothing over neighbours must do better.
  std::vector<double> raw;
  for (const auto& s : contacts) {
    if (s.f_surface.norm() > 3.0) raw.push_back(AngleDeg(s.f_surface, s.p_base_tool - c));
  }
  std::sort(raw.begin(), raw.end());
  EXPECT_LT(angles[angles.size() * 95 / 100], 0.7 * raw[raw.size() * 95 / 100]);
  EXPECT_LT(angles[angles.size() * 95 / 100], 3.0);
  EXPECT_LT(worst_distance, 0.001);
  EXPECT_EQ(r.stages.front().kept, 2000);
}

TEST(PerceiveContacts, NoRowInContactIsAnInputError) {
  std::vector<ContactSample> contacts(5);
  for (auto& s : contacts) s.f_surface = Eigen::Vector3d(0, 0, 2.5);
  try {
    PerceiveContacts(contacts, PerceptionOptions{});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no row"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace glide
