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

#include <cstdio>
#include <filesystem>
#include <functional>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/capture.h"
#include "io/formats.h"
#include "perception/perception.h"
#include "surface/mesh_scene.h"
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
