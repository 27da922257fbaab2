#include "apps/synth/synth.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <numeric>

#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "surface/mesh_scene.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

double Median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const auto at = values.begin() + static_cast<std::ptrdiff_t>(q * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), at, values.end());
  return *at;
}

/// Back-projects a capture's depth into the base frame: 3 x (w*h), NaN where no reading.
Eigen::Matrix3Xd BaseFramePoints(const DepthImage& depth, const CameraIntrinsics& camera, const Eigen::Isometry3d& T) {
  const Eigen::Matrix3Xd p_camera = BackProjectDepth(depth, camera);
  Eigen::Matrix3Xd p_base = (T.linear() * p_camera).colwise() + T.translation();
  return p_base;
}

struct Distances {
  std::vector<double> workpiece;  // |distance to truth| of valid workpiece pixels [m]
  std::vector<double> table;      // |z - table_z| of valid table pixels [m]
};

Distances MeasureBackProjection(const synth::SynthCapture& capture, bool skip_flying) {
  const Eigen::Matrix3Xd points = BaseFramePoints(capture.frames[0], capture.camera, capture.T_base_camera);
  const MeshScene truth(capture.scene.workpiece, "truth");
  Distances result;
  std::vector<Eigen::Index> workpiece_pixels;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!points.col(i).allFinite()) continue;
    const auto k = static_cast<std::size_t>(i);
    if (skip_flying && (capture.flags[k] & synth::kPixelFlying)) continue;
    if (capture.label[k] == synth::kLabelWorkpiece) workpiece_pixels.push_back(i);
    if (capture.label[k] == synth::kLabelTable) result.table.push_back(std::abs(points(2, i) - capture.scene.table_z_m));
  }
  Eigen::Matrix3Xd selected(3, static_cast<Eigen::Index>(workpiece_pixels.size()));
  for (std::size_t j = 0; j < workpiece_pixels.size(); ++j) selected.col(static_cast<Eigen::Index>(j)) = points.col(workpiece_pixels[j]);
  std::vector<ClosestPoint> closest;
  truth.ClosestBatch(selected, closest);
  for (const auto& c : closest) result.workpiece.push_back(c.found ? c.distance : 1.0);
  return result;
}

class SynthScenes : public ::testing::TestWithParam<const char*> {};

TEST_P(SynthScenes, BackProjectedDepthLandsOnTruthAndTable) {
  synth::SynthOptions options;
  options.scene = GetParam();
  options.seed = 17;
  const synth::SynthCapture capture = synth::Synthesize(options);
  ASSERT_EQ(capture.frames[0].width, 512);
  ASSERT_EQ(capture.frames[0].height, 424);
  const Distances all = MeasureBackProjection(capture, /*skip_flying=*/false);
  EXPECT_GT(all.workpiece.size(), 3000U) << "the workpiece should fill a good part of the frame";
  EXPECT_GT(all.table.size(), 10000U);
  std::printf("[ synth    ] %s: %zu workpiece pixels, median %.3f mm to truth; table median %.3f mm\n", GetParam(),
              all.workpiece.size(), 1e3 * Median(all.workpiece), 1e3 * Median(all.table));
  EXPECT_LT(Median(all.workpiece), 0.002) << "median distance of workpiece pixels to truth.ply";
  EXPECT_LT(Median(all.table), 0.002) << "median distance of table pixels to the table plane";
  // Away from depth edges, nearly every pixel is within 4 sigma_max of the surface.
  const Distances clean = MeasureBackProjection(capture, /*skip_flying=*/true);
  EXPECT_LT(Quantile(clean.workpiece, 0.99), 4.0 * options.noise.sigma_max_m + 0.001);
  // The frame has the defects the model promises: dropouts, grazing/invalid and flying pixels.
  int dropouts = 0, flying = 0, zero = 0;
  for (std::size_t i = 0; i < capture.flags.size(); ++i) {
    dropouts += (capture.flags[i] & synth::kPixelDropout) ? 1 : 0;
    flying += (capture.flags[i] & synth::kPixelFlying) ? 1 : 0;
    zero += capture.frames[0].data[i] == 0 ? 1 : 0;
  }
  EXPECT_GT(dropouts, 100);
  EXPECT_GT(flying, 50);
  EXPECT_GT(zero, dropouts);
}

INSTANTIATE_TEST_SUITE_P(BuiltIn, SynthScenes, ::testing::Values("mirror", "plane", "wave"));

TEST(Synth, MirrorPutsThePaperTargetOnItsFaceAndTheStartAboveIt) {
  const synth::SceneGeometry mirror = synth::MirrorScene();
  const MeshScene scene(mirror.workpiece, "mirror");
  EXPECT_LT(std::abs(scene.SignedDistance(synth::kPaperTarget)), 0.0005);
  // x0 is in free space, above the mirror (a ray straight down from it hits the face).
  EXPECT_GT(scene.SignedDistance(synth::kPaperStart), 0.03);
  const auto below = scene.Intersect(synth::kPaperStart, {0.0, 0.0, -1.0});
  ASSERT_TRUE(below.has_value());
  EXPECT_GT(below->normal.z(), 0.9);
  EXPECT_NEAR(below->t, 0.055, 0.01);
  // Outline about 0.12 x 0.20 m; convex shell: inside the housing negative, above positive.
  const Eigen::Vector3d lo = mirror.workpiece.vertices.rowwise().minCoeff();
  const Eigen::Vector3d hi = mirror.workpiece.vertices.rowwise().maxCoeff();
  EXPECT_NEAR(hi.x() - lo.x(), 0.12, 1e-3);
  EXPECT_NEAR(hi.y() - lo.y(), 0.20, 1e-3);
  EXPECT_NEAR(lo.z(), mirror.table_z_m, 1e-12);
  EXPECT_LT(scene.SignedDistance({0.356, -0.02, mirror.table_z_m + 0.02}), 0.0);
  EXPECT_GT(scene.SignedDistance({0.356, -0.02, hi.z() + 0.01}), 0.0);
  EXPECT_GT(scene.SignedDistance({0.356, 0.2, mirror.table_z_m + 0.02}), 0.0);
}

TEST(Synth, PlaneNoiseMatchesTheConfiguredModel) {
  synth::SynthOptions options;
  options.scene = "plane";
  options.seed = 5;
  options.noise.sigma_ref_m = 0.0015;
  const synth::SynthCapture capture = synth::Synthesize(options);
  const Eigen::Matrix2Xd rays = PixelRays(capture.camera);
  double sum = 0.0, sum_squares = 0.0, expected_variance = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < capture.frames[0].data.size(); ++i) {
    if (capture.label[i] != synth::kLabelWorkpiece || capture.frames[0].data[i] == 0) continue;
    if (capture.flags[i] & synth::kPixelFlying) continue;
    const auto col = static_cast<Eigen::Index>(i);
    const double ray_scale = std::sqrt(rays(0, col) * rays(0, col) + rays(1, col) * rays(1, col) + 1.0);
    const double error = capture.frames[0].data[i] * 0.001 - capture.ideal_z[i];
    sum += error;
    sum_squares += error * error;
    const double sigma_z = capture.sigma[i] / ray_scale;
    expected_variance += sigma_z * sigma_z + 1e-6 / 12.0;  // plus 1 mm quantisation
    ++n;
  }
  ASSERT_GT(n, 3000);
  const double mean = sum / n;
  const double std_measured = std::sqrt(sum_squares / n - mean * mean);
  const double std_expected = std::sqrt(expected_variance / n);
  std::printf("[ synth    ] plane depth error: mean %.3f mm, std %.3f mm, model %.3f mm (%d pixels)\n", 1e3 * mean,
              1e3 * std_measured, 1e3 * std_expected, n);
  EXPECT_LT(std::abs(mean), 0.0002);
  EXPECT_GT(std_measured, 0.9 * std_expected);
  EXPECT_LT(std_measured, 1.1 * std_expected);
  EXPECT_GT(std_expected, 0.001);  // the 1-3 mm regime
  EXPECT_LT(std_expected, 0.003);
}

TEST(Synth, WithoutNoiseDepthIsTheQuantisedTruth) {
  synth::SynthOptions options;
  options.scene = "wave";
  options.noise.enabled = false;
  const synth::SynthCapture capture = synth::Synthesize(options);
  int checked = 0;
  for (std::size_t i = 0; i < capture.frames[0].data.size(); ++i) {
    if (capture.frames[0].data[i] == 0) continue;
    EXPECT_LE(std::abs(capture.frames[0].data[i] * 0.001 - capture.ideal_z[i]), 0.0005 + 1e-6);
    ++checked;
  }
  EXPECT_GT(checked, 100000);
}

TEST(Synth, TaughtContactsAreOneToolRadiusFromTruthAlongTheNormal) {
  synth::SynthOptions options;
  options.scene = "mirror";
  options.seed = 9;
  const synth::SynthCapture capture = synth::Synthesize(options);
  ASSERT_EQ(capture.contacts.size(), capture.in_contact.size());
  ASSERT_GT(capture.contacts.size(), 300U);
  EXPECT_LE(capture.contacts.size(), 4000U);
  const MeshScene truth(capture.scene.workpiece, "truth");
  const double r = options.contacts.tool_radius_m;
  int touching = 0, free_rows = 0;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (std::size_t k = 0; k < capture.contacts.size(); ++k) {
    const ContactSample& row = capture.contacts[k];
    if (k > 0) {
      EXPECT_GT(row.t, capture.contacts[k - 1].t);
    }
    const ClosestPoint closest = truth.Closest(row.p_base_tool);
    ASSERT_TRUE(closest.found);
    const double force = row.f_surface.norm();
    if (capture.in_contact[k]) {
      ++touching;
      EXPECT_NEAR(closest.distance, r, 1e-4) << "row " << k;
      EXPECT_GE(force, 5.0 - 1e-9);
      EXPECT_LE(force, 15.0 + 1e-9);
      // Along the true outward normal (the surface pushes the tool out), within the noise.
      const Eigen::Vector3d outward = (row.p_base_tool - closest.point).normalized();
      EXPECT_GT(row.f_surface.normalized().dot(outward), std::cos(15.0 * 3.14159265 / 180.0)) << "row " << k;
      lo = lo.cwiseMin(row.p_base_tool.head<2>());
      hi = hi.cwiseMax(row.p_base_tool.head<2>());
    } else {
      ++free_rows;
      EXPECT_LT(force, 0.5);
      EXPECT_GT(closest.distance, r + 0.005);
    }
  }
  EXPECT_GT(free_rows, 10);
  EXPECT_GT(touching, 10 * free_rows / 2);
  // The strokes cover the face: the mirror is 0.12 x 0.20 m.
  EXPECT_GT(hi.x() - lo.x(), 0.09);
  EXPECT_GT(hi.y() - lo.y(), 0.15);
}

TEST(Synth, WrittenCaptureReadsBackAndSameSeedGivesIdenticalFiles) {
  test::TempDir dir;
  synth::SynthOptions options;
  options.scene = "plane";
  options.seed = 21;
  const synth::SynthCapture capture = synth::Synthesize(options);
  synth::WriteCapture(dir / "a", capture, false);
  synth::WriteCapture(dir / "b", synth::Synthesize(options), false);
  options.seed = 22;
  synth::WriteCapture(dir / "c", synth::Synthesize(options), false);
  for (const char* name : {"depth.png", "camera.json", "extrinsics.json", "truth.ply", "scene.json", "contacts.csv"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / "a" / name)) << name;
    EXPECT_EQ(test::ReadText(dir / "a" / name), test::ReadText(dir / "b" / name)) << name << " differs for one seed";
  }
  EXPECT_NE(test::ReadText(dir / "a" / "depth.png"), test::ReadText(dir / "c" / "depth.png"));
  EXPECT_NE(test::ReadText(dir / "a" / "contacts.csv"), test::ReadText(dir / "c" / "contacts.csv"));
  EXPECT_EQ(test::ReadText(dir / "a" / "truth.ply"), test::ReadText(dir / "c" / "truth.ply"));

  // Through io's readers: the read capture back-projects onto the read truth.
  const Capture read = ReadCapture(dir / "a");
  ASSERT_TRUE(read.T_base_camera.has_value());
  ASSERT_TRUE(read.truth.has_value());
  ASSERT_TRUE(read.scene.has_value());
  ASSERT_TRUE(read.contacts.has_value());
  EXPECT_EQ(read.contacts->size(), capture.contacts.size());
  EXPECT_DOUBLE_EQ((*read.scene)["tool_radius_m"].get<double>(), 0.005);
  EXPECT_DOUBLE_EQ((*read.scene)["table_plane"]["d"].get<double>(), -capture.scene.table_z_m);
  const Eigen::Matrix3Xd points = BaseFramePoints(read.frames[0], read.camera, *read.T_base_camera);
  const MeshScene truth(*read.truth, "truth.ply");
  std::vector<double> distances;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!points.col(i).allFinite() || capture.label[static_cast<std::size_t>(i)] != synth::kLabelWorkpiece) continue;
    distances.push_back(truth.Closest(points.col(i)).distance);
  }
  ASSERT_GT(distances.size(), 3000U);
  EXPECT_LT(Median(distances), 0.002);

  // A non-empty folder is refused unless overwrite.
  EXPECT_THROW(synth::WriteCapture(dir / "a", capture, false), InputError);
  EXPECT_NO_THROW(synth::WriteCapture(dir / "a", capture, true));
}

TEST(Synth, RejectsBadOptionsWithTheirName) {
  synth::SynthOptions options;
  options.scene = "teapot";
  try {
    (void)synth::Synthesize(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("teapot"), std::string::npos) << e.what();
  }
  options.scene = "mesh";
  EXPECT_THROW((void)synth::Synthesize(options), InputError);
  options.scene = "plane";
  options.noise.dropout_rate = 1.5;
  try {
    (void)synth::Synthesize(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("dropout_rate"), std::string::npos) << e.what();
  }
}

TEST(SynthCli, WritesACaptureAndRefusesANonEmptyFolder) {
  test::TempDir dir;
  const std::string out = (dir / "cap").string();
  auto result = test::RunGlide({"synth", "wave", "--out", out, "--seed", "4"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find(out), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "cap" / "depth.png"));
  result = test::RunGlide({"synth", "wave", "--out", out});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("not empty"), std::string::npos) << result.err;
  result = test::RunGlide({"synth", "wave", "--out", out, "--overwrite", "--no-noise"});
  EXPECT_EQ(result.exit_code, 0) << result.err;
  result = test::RunGlide({"synth", "teapot", "--out", (dir / "other").string()});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("teapot"), std::string::npos) << result.err;
  result = test::RunGlide({"synth", "--out", (dir / "other").string()});
  EXPECT_EQ(result.exit_code, 2);
}

TEST(SynthCli, FramesAreWrittenAsDepthFolderWithTheFirstFrameTheOneFrameCapture) {
  test::TempDir dir;
  auto result = test::RunGlide({"synth", "plane", "--out", (dir / "one").string(), "--seed", "5"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  result = test::RunGlide({"synth", "plane", "--out", (dir / "four").string(), "--seed", "5", "--frames", "4"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "four" / "depth.png"));
  const Capture four = ReadCapture(dir / "four");
  ASSERT_EQ(four.frames.size(), 4u);
  EXPECT_EQ(test::ReadText(dir / "four" / "depth" / "000000.png"), test::ReadText(dir / "one" / "depth.png"));
  // Independent noise: the frames differ in most of their readings, not in their mean.
  for (std::size_t f = 1; f < four.frames.size(); ++f) {
    long long differ = 0, both = 0;
    double sum = 0.0;
    for (std::size_t i = 0; i < four.frames[0].data.size(); ++i) {
      const int a = four.frames[0].data[i], b = four.frames[f].data[i];
      if (a == 0 || b == 0) continue;
      ++both;
      differ += a != b ? 1 : 0;
      sum += b - a;
    }
    EXPECT_GT(differ, both / 2) << "frame " << f;
    EXPECT_LT(std::abs(sum / static_cast<double>(both)), 0.05) << "frame " << f << ": mean difference [mm]";
  }
  EXPECT_EQ(nlohmann::json::parse(test::ReadText(dir / "four" / "scene.json"))["provenance"]["options"]["frames"], 4)
      << test::ReadText(dir / "four" / "scene.json");
  result = test::RunGlide({"synth", "plane", "--out", (dir / "bad").string(), "--frames", "0"});
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("--frames"), std::string::npos) << result.err;
}

TEST(SynthRealData, ScannedPartRenderedWithMeshLandsOnItsTruth) {
  GLIDE_REQUIRE_REAL_DATA();
  const auto part = test::RealDataFile("rosind_training_snp_part_scan.ply");
  test::TempDir dir;
  const auto result = test::RunGlide({"synth", "--mesh", part.string(), "--out", (dir / "part").string(), "--seed", "2"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const Capture capture = ReadCapture(dir / "part");
  ASSERT_TRUE(capture.truth.has_value() && capture.T_base_camera.has_value() && capture.scene.has_value());
  const double table_z = (*capture.scene)["table_z_m"].get<double>();
  // The placed truth is the real mesh, moved onto the table.
  const TriangleMesh original = ReadMeshPly(part);
  ASSERT_EQ(capture.truth->triangles.cols(), original.triangles.cols());
  EXPECT_NEAR(capture.truth->vertices.row(2).minCoeff(), table_z, 1e-6);
  const Eigen::Matrix3Xd points = BaseFramePoints(capture.frames[0], capture.camera, *capture.T_base_camera);
  const MeshScene truth(*capture.truth, "part");
  std::vector<double> distances;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!points.col(i).allFinite() || points(2, i) < table_z + 0.01) continue;  // off the table: the part
    distances.push_back(truth.Closest(points.col(i)).distance);
  }
  std::printf("[ synth    ] scanned part: %zu pixels on it, median %.3f mm, p90 %.3f mm to its truth\n", distances.size(),
              1e3 * Median(distances), 1e3 * Quantile(distances, 0.9));
  EXPECT_GT(distances.size(), 5000U) << "the part should be well visible";
  EXPECT_LT(Median(distances), 0.002);
  EXPECT_LT(Quantile(distances, 0.9), 0.006);
}

TEST(Synth, AMeshIsStoodOnItsGivenUpAxisTurnedAndScaled) {
  // A 4 x 2 x 1 cm box-like mesh: two triangles at each of its six faces' corners suffice.
  TriangleMesh box;
  box.vertices.resize(3, 8);
  for (int i = 0; i < 8; ++i) box.vertices.col(i) = Eigen::Vector3d((i & 1) ? 0.04 : 0.0, (i & 2) ? 0.02 : 0.0, (i & 4) ? 0.01 : 0.0);
  box.triangles.resize(3, 12);
  box.triangles << 0, 0, 4, 4, 0, 0, 2, 2, 0, 0, 1, 1,  //
      2, 3, 5, 7, 1, 5, 6, 7, 4, 6, 3, 7,               //
      3, 1, 7, 6, 5, 4, 7, 3, 6, 2, 7, 5;
  test::TempDir dir;
  WriteMeshPly(dir / "box.ply", box);
  const auto extent = [](const TriangleMesh& m) {
    return Eigen::Vector3d(m.vertices.rowwise().maxCoeff() - m.vertices.rowwise().minCoeff());
  };
  synth::MeshPlacement placement;
  placement.up = "+x";  // the 4 cm side stands up
  placement.scale = 0.5;
  const synth::SceneGeometry scene = synth::MeshFileScene(dir / "box.ply", placement);
  EXPECT_NEAR(extent(scene.workpiece).z(), 0.02, 1e-9);
  EXPECT_NEAR(extent(scene.workpiece).head<2>().maxCoeff(), 0.01, 1e-9);
  EXPECT_NEAR(scene.workpiece.vertices.row(2).minCoeff(), scene.table_z_m, 1e-9);
  placement.yaw_deg = 90.0;
  placement.up = "+z";
  placement.scale = 1.0;
  const synth::SceneGeometry turned = synth::MeshFileScene(dir / "box.ply", placement);
  EXPECT_NEAR(extent(turned.workpiece).x(), 0.02, 1e-9);  // the 4 cm side now along y
  EXPECT_NEAR(extent(turned.workpiece).y(), 0.04, 1e-9);
  for (const auto& [up, scale, name] : {std::tuple{"sideways", 1.0, "up axis"}, std::tuple{"+z", 0.0, "scale"},
                                        std::tuple{"+z", 1e-4, "1 mm"}}) {
    synth::MeshPlacement bad;
    bad.up = up;
    bad.scale = scale;
    try {
      (void)synth::MeshFileScene(dir / "box.ply", bad);
      ADD_FAILURE() << "accepted " << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace glide
