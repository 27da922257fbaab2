// Sixteen frames of one view against one, on captures of shapes nothing here was tuned on (a
// sphere cap, a capped cylinder lying on the table, the upper half of a torus, and the
// scanned part of the real data), rendered by `glide synth --mesh --frames 16` at synth's
// default noise, then perceived and fitted with the defaults. The one-frame capture is the
// same capture's first frame (synth's frame 0 is its one-frame capture), so both are
// measured in the same test on the same scene: the share of perceived points within 1.5 mm
// of the truth, and Gamma and its normal over the surface the camera saw
// (tests/support/seen_truth.h, a +/- 2 mm band). Named *Slow*: eight fits.
//
// Asserted: the perception target (99 % of the points within 1.5 mm) and a field better than
// one frame's on every shape. The field's own targets for 16 frames (band RMS <= 0.15 mm,
// normals p95 <= 1.5 deg) are printed: they are met on the sphere cap; on the cylinder,
// the torus and the scan the field's bias and its rounding of curvature and creases, not the
// data's noise, are what is left (docs/perception.md, "Multi-frame captures").

#include <cmath>
#include <cstdio>
#include <random>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/synth/synth.h"
#include "apps/pipeline/observed_views.h"
#include "io/capture.h"
#include "io/formats.h"
#include "perception/perception.h"
#include "surface/mesh_scene.h"
#include "surface/observed_space.h"
#include "surface/svr_fit.h"
#include "tests/support/analytic_shapes.h"
#include "tests/support/seen_truth.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 16;
constexpr double kBand = 0.002;  // [m] half width of the band Gamma is measured in

struct Figures {
  double within = 0.0;  // share of perceived points within 1.5 mm of the truth
  long long points = 0;
  double noise_m = 0.0;  // the fit's own noise estimate
  test::SeenTruthFigures seen;
};

using PlacedFor = std::function<test::PlacedShape(const fs::path& capture)>;

Figures Measure(const fs::path& capture_dir, const PlacedFor& placed_for, std::uint64_t seed) {
  const Capture capture = ReadCapture(capture_dir);
  const PerceptionResult perceived = PerceiveCapture(capture, {});
  const MeshScene truth(*capture.truth, "truth");
  Figures f;
  f.points = perceived.cloud.size();
  long long within = 0;
  for (Eigen::Index i = 0; i < perceived.cloud.size(); ++i) {
    within += truth.Closest(perceived.cloud.points.col(i), 0.0015).found ? 1 : 0;
  }
  f.within = static_cast<double>(within) / static_cast<double>(f.points);
  const FieldFit fit = FitDistanceField(perceived.cloud, FitOptions{}, capture_dir.string());
  f.noise_m = fit.stats.scale.noise;
  const test::PlacedShape shape = placed_for(capture_dir);
  f.seen = test::MeasureSeenTruth(capture, fit.field, perceived.cloud, shape.sd, shape.normal, seed + 1000, kBand);
  return f;
}

void CheckShape(const std::string& name, const TriangleMesh& mesh, const PlacedFor& placed_for, std::uint64_t seed) {
  SCOPED_TRACE(name);
  const test::TempDir dir;
  const fs::path mesh_path = dir / (name + ".ply"), many = dir / "many", one = dir / "one";
  WriteMeshPly(mesh_path, mesh);
  const auto r = test::RunGlide({"synth", "--mesh", mesh_path.string(), "--seed", std::to_string(seed), "--frames",
                                 std::to_string(kFrames), "--out", many.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  fs::create_directories(one);
  for (const char* file : {"camera.json", "extrinsics.json", "truth.ply", "scene.json"}) fs::copy(many / file, one / file);
  fs::copy(many / "depth" / "000000.png", one / "depth.png");

  const Figures a = Measure(one, placed_for, seed), b = Measure(many, placed_for, seed);
  for (const auto& [label, f] : {std::pair{"1 frame  ", a}, std::pair{"16 frames", b}}) {
    std::printf("%s %s (seed %llu): %lld points, %.2f %% within 1.5 mm; Gamma in +/-2 mm: RMS %.3f mm, mean %+.3f mm; "
                "normal p95 %.2f deg (%zu samples); fit noise %.3f mm\n",
                name.c_str(), label, static_cast<unsigned long long>(seed), f.points, 100.0 * f.within,
                f.seen.band_rms_m * 1e3, f.seen.band_mean_m * 1e3, f.seen.normal_p95_deg, f.seen.samples,
                f.noise_m * 1e3);
  }
  ASSERT_GT(b.seen.samples, 1000u);
  EXPECT_GE(b.within, 0.99);
  // Better than one frame, measured here: the points, the fit's noise, the field.
  EXPECT_GT(b.within, a.within);
  EXPECT_LT(b.noise_m, 0.5 * a.noise_m);
  EXPECT_LT(b.seen.band_rms_m, a.seen.band_rms_m);
  EXPECT_LE(b.seen.normal_p95_deg, a.seen.normal_p95_deg);
}

// Robustness: one frame of 16 spoilt, the fused depth on the workpiece's pixels against the
// fusion of the 16 good frames. Fast (no fit): not *Slow*.
struct Shift {
  double mean_mm = 0.0, rms_mm = 0.0;
  long long pixels = 0;
};

Shift FusedShift(const synth::SynthCapture& s, const std::vector<DepthImage>& frames) {
  const FusedDepth clean = FuseDepthFrames(s.frames, s.camera, {});
  const FusedDepth spoilt = FuseDepthFrames(frames, s.camera, {});
  Shift out;
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < s.label.size(); ++i) {
    if (s.label[i] != synth::kLabelWorkpiece || std::isnan(clean.depth.z[i]) || std::isnan(spoilt.depth.z[i])) continue;
    const double d = (spoilt.depth.z[i] - clean.depth.z[i]) * 1e3;
    sum += d;
    sum2 += d * d;
    ++out.pixels;
  }
  out.mean_mm = sum / static_cast<double>(out.pixels);
  out.rms_mm = std::sqrt(sum2 / static_cast<double>(out.pixels));
  return out;
}

synth::SynthOptions WaveFrames(std::uint64_t seed) {
  synth::SynthOptions o;
  o.scene = "wave";
  o.seed = seed;
  o.frames = kFrames;
  return o;
}

TEST(MultiFrame, ABurstOfFlyingPixelsInOneFrameDoesNotMoveTheFusedSurface) {
  const synth::SynthCapture s = synth::Synthesize(WaveFrames(665));
  std::vector<DepthImage> frames = s.frames;
  std::mt19937 rng(666);
  std::uniform_int_distribution<int> wild(500, 4000);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (auto& d : frames[7].data) {
    if (unit(rng) < 0.1) d = static_cast<std::uint16_t>(wild(rng));
  }
  const Shift shift = FusedShift(s, frames);
  std::printf("burst in one frame: fused workpiece moved %+.4f mm on average, RMS %.3f mm (%lld pixels)\n",
              shift.mean_mm, shift.rms_mm, shift.pixels);
  ASSERT_GT(shift.pixels, 5000);
  EXPECT_LT(std::abs(shift.mean_mm), 0.05);
  EXPECT_LT(shift.rms_mm, 0.2);
}

TEST(MultiFrame, OneFrameFromAMovedCameraDoesNotMoveTheFusedSurface) {
  const synth::SynthCapture s = synth::Synthesize(WaveFrames(667));
  // The camera 5 mm nearer along its axis, then 5 mm sideways (a turn about the workpiece),
  // for one frame; the extrinsics stay the recorded ones.
  for (const bool sideways : {false, true}) {
    synth::SynthOptions moved = WaveFrames(668);
    moved.frames = 1;
    const double distance = (s.T_base_camera.translation() - s.scene.look_at).norm();
    if (sideways) {
      moved.camera.distance_m = distance;
      moved.camera.azimuth_deg += 0.005 / (distance * std::cos(moved.camera.elevation_deg * M_PI / 180.0)) * 180.0 / M_PI;
    } else {
      moved.camera.distance_m = distance - 0.005;
    }
    std::vector<DepthImage> frames = s.frames;
    frames[7] = synth::Synthesize(moved).frames.front();
    const Shift shift = FusedShift(s, frames);
    std::printf("one frame moved 5 mm %s: fused workpiece moved %+.4f mm on average, RMS %.3f mm (%lld pixels)\n",
                sideways ? "sideways" : "nearer", shift.mean_mm, shift.rms_mm, shift.pixels);
    ASSERT_GT(shift.pixels, 5000);
    EXPECT_LT(std::abs(shift.mean_mm), 0.05) << (sideways ? "sideways" : "nearer");
    EXPECT_LT(shift.rms_mm, 0.2) << (sideways ? "sideways" : "nearer");
  }
}

PlacedFor Analytic(const test::SignedDistance& sd) {
  return [sd](const fs::path& capture) {
    const nlohmann::json scene = nlohmann::json::parse(test::ReadText(capture / "scene.json"));
    const nlohmann::json& t = scene.at("details").at("translation_m");
    return test::Translated(sd, Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>()));
  };
}

TEST(SlowMultiFrame, SixteenFramesOfASphereCap) {
  const test::Shape s = test::SphereCap();
  CheckShape(s.name, test::Triangulate(s), Analytic(s.sd), 661);
}

TEST(SlowMultiFrame, SixteenFramesOfALyingCylinder) {
  const test::Shape s = test::LyingCylinder();
  CheckShape(s.name, test::Triangulate(s), Analytic(s.sd), 662);
}

TEST(SlowMultiFrame, SixteenFramesOfATorusTop) {
  const test::Shape s = test::TorusTop();
  CheckShape(s.name, test::Triangulate(s), Analytic(s.sd), 663);
}

TEST(SlowMultiFrame, SixteenFramesOfTheScannedPart) {
  const auto real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  CheckShape("scanned_part", ReadMeshPly(*real / "rosind_training_snp_part_scan.ply"),
             [](const fs::path& capture) { return test::MeshShape(ReadMeshPly(capture / "truth.ply")); }, 664);
}

}  // namespace
}  // namespace glide

namespace glide {
namespace {

// Two views of the bundled mirror's scene from opposite azimuths, 16 frames each, the second
// view's extrinsics 3 mm / 0.5 deg off (seed 669): registered, merged, fitted. The face seen
// from both sides pins only 3 of the 6 motions (its height and tilts); along it and about its
// normal it lets one view slide on the other, so the registration keeps the recorded pose in
// those directions and the test holds the error across the surface (what makes a double
// layer) rather than along it (docs/perception.md, "Multi-view captures").
TEST(SlowMultiView, TwoOppositeViewsOfTheMirrorRegisterMergeAndTrustBothWalls) {
  synth::SynthOptions o;
  o.scene = "mirror";
  o.seed = 669;
  o.frames = kFrames;
  o.views = 2;
  o.extrinsic_error_mm = 3.0;
  o.extrinsic_error_deg = 0.5;
  const std::vector<synth::SynthCapture> views = synth::SynthesizeViews(o);
  const test::TempDir dir;
  synth::WriteViews(dir / "capture", views, false);
  const Capture capture = ReadCapture(dir / "capture");
  ASSERT_EQ(capture.views.size(), 2u);
  const PerceptionResult perceived = PerceiveCapture(capture, {});
  ASSERT_EQ(perceived.views.size(), 2u);
  const PerceivedView& second = perceived.views[1];
  std::printf("%s\n", second.ToJson().dump().c_str());
  ASSERT_TRUE(second.refined) << second.note;
  EXPECT_EQ(second.pinned_directions, 3);
  EXPECT_LE(second.overlap_rms_after_m, 0.0003);
  EXPECT_LT(second.overlap_rms_after_m, 0.25 * second.overlap_rms_before_m);

  // What is left of the injected error at the merged points of the face (the overlap, normals
  // within 60 deg of up): across the surface (along the normals: what would make a double
  // layer) and along it, before and after.
  const SurfaceCloud& cloud = perceived.cloud;
  auto residual = [&](const Eigen::Isometry3d& pose) {
    const Eigen::Isometry3d error = pose * views[1].T_base_camera.inverse();
    double across = 0.0, along = 0.0;
    long long n_face = 0;
    for (Eigen::Index i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3d normal = cloud.normals.col(i).normalized();
      if (normal.z() < 0.5) continue;
      const Eigen::Vector3d d = error * cloud.points.col(i) - cloud.points.col(i);
      const double n = normal.dot(d);
      across += n * n;
      along += d.squaredNorm() - n * n;
      ++n_face;
    }
    return std::pair{std::sqrt(across / static_cast<double>(n_face)), std::sqrt(along / static_cast<double>(n_face))};
  };
  const auto [across_before, along_before] = residual(*views[1].recorded_T_base_camera);
  const auto [across_after, along_after] = residual(second.T_base_camera);
  std::printf("second view's pose error at the points: across the surface %.3f -> %.3f mm, along it %.3f -> %.3f mm\n",
              across_before * 1e3, across_after * 1e3, along_before * 1e3, along_after * 1e3);
  EXPECT_LE(across_after, 0.0003);
  EXPECT_LT(across_after, 0.25 * across_before);

  // The field fitted to the merged points, its observed space from both views.
  FieldFit fit = FitDistanceField(cloud, FitOptions{}, "two views");
  AttachCaptureObservedSpace(fit.field, perceived, fit.stats.scale.noise, &capture);
  ASSERT_NE(fit.field.observed_space(), nullptr);
  EXPECT_EQ(fit.field.observed_space()->cameras().size(), 2u);
  // Each view's near housing wall (wall triangles of the truth facing its camera) and the
  // face: the share of their area-uniform samples where the field is trusted, and the
  // zero set against the truth there (|Gamma| at the truth's samples).
  const TriangleMesh& truth = *capture.truth;
  std::mt19937 rng(670);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (std::size_t v = 0; v < 2; ++v) {
    const Eigen::Vector3d eye = views[v].T_base_camera.translation();
    long long samples = 0, trusted = 0;
    double worst = 0.0;
    for (Eigen::Index f = 0; f < truth.triangles.cols(); ++f) {
      const Eigen::Vector3d a = truth.vertices.col(truth.triangles(0, f)), b = truth.vertices.col(truth.triangles(1, f)),
                            c = truth.vertices.col(truth.triangles(2, f));
      const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
      const Eigen::Vector3d centre = (a + b + c) / 3.0;
      if (std::abs(n.z()) > 0.5 || n.dot(eye - centre) <= 0.0 || centre.z() < 0.01) continue;  // this view's walls
      const double r1 = std::sqrt(unit(rng)), r2 = unit(rng);
      const Eigen::Vector3d q = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c;
      ++samples;
      if (fit.field.Space(q) == FieldSpace::kTrusted) {
        ++trusted;
        worst = std::max(worst, std::abs(fit.field.Gamma(q)));
      }
    }
    std::printf("view %zu's near walls: %lld samples, %.1f %% trusted, worst |Gamma| there %.3f mm\n", v, samples,
                100.0 * static_cast<double>(trusted) / static_cast<double>(samples), worst * 1e3);
    ASSERT_GT(samples, 50);
    // Each view's walls are trusted where it saw them (the lower centimetre or so goes with the
    // table's band; a one-view capture trusts none of the far walls).
    EXPECT_GE(static_cast<double>(trusted) / static_cast<double>(samples), 0.4) << "view " << v;
  }
}

}  // namespace
}  // namespace glide
