// The report judges what the capture saw: on captures of shapes nothing here was tuned on
// (a sphere cap, a capped cylinder lying on the table, the upper half of a torus, rendered with
// `glide synth --mesh`, and the scanned part of the real data), `glide report`'s vs_truth
// agrees with an independent computation of the same quantities, and passes its thresholds
// where that computation says the field is within them.
//
// The independent computation (tests/support/seen_truth.h, a +/- 5 mm band) uses none of
// the report's code. Named *Slow*: four fits.

#include <cmath>
#include <functional>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/synth/synth.h"
#include "io/capture.h"
#include "io/formats.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"
#include "tests/support/analytic_shapes.h"
#include "tests/support/seen_truth.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

using test::PlacedShape;
using test::SignedDistance;
using test::Triangulate;

// synth --mesh, perceive, fit (auto, the defaults) and report through the CLI; then the
// independent computation and the comparison.
// `sd_at(shift, placed_truth)`: the placed shape, given synth's translation of the mesh and the
// placed truth mesh.
using PlacedDistance = std::function<PlacedShape(const Eigen::Vector3d&, const TriangleMesh&)>;

void CheckShape(const std::string& name, const TriangleMesh& mesh, const PlacedDistance& sd_at, std::uint64_t seed) {
  SCOPED_TRACE(name);
  const test::TempDir dir;
  const fs::path mesh_path = dir / (name + ".ply"), capture = dir / "capture";
  WriteMeshPly(mesh_path, mesh);
  auto r = test::RunGlide({"synth", "--mesh", mesh_path.string(), "--seed", std::to_string(seed), "--out", capture.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::RunGlide({"perceive", capture.string(), "--out", (dir / "cloud.ply").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::RunGlide({"fit", capture.string(), "--out", (dir / "field.model").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = test::RunGlide({"report", "--model", (dir / "field.model").string(), "--cloud", (dir / "cloud.ply").string(),
                      "--truth", (capture / "truth.ply").string(), "--out", (dir / "report").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json metrics = nlohmann::json::parse(test::ReadText(dir / "report" / "metrics.json"));
  const nlohmann::json& vs_truth = metrics.at("vs_truth");
  ASSERT_EQ(vs_truth.at("part"), "seen");
  ASSERT_TRUE(vs_truth.at("observed").get<bool>());

  // The shape's placement: synth only translates (the shapes' mean normals point up).
  const nlohmann::json scene = nlohmann::json::parse(test::ReadText(capture / "scene.json"));
  const nlohmann::json& shift_json = scene.at("details").at("translation_m");
  const Eigen::Vector3d shift(shift_json[0].get<double>(), shift_json[1].get<double>(), shift_json[2].get<double>());
  const PlacedShape placed = sd_at(shift, ReadMeshPly(capture / "truth.ply"));
  const FieldModel model = ReadFieldModel(dir / "field.model");
  const test::SeenTruthFigures ind = test::MeasureSeenTruth(ReadCapture(capture), model.field, ReadCloud(dir / "cloud.ply"),
                                                            placed.sd, placed.normal, seed + 1000, 0.005);
  ASSERT_GT(ind.samples, 1000u);

  const double report_band = vs_truth.at("band_rms_m").get<double>();
  const double report_normal = vs_truth.at("normal_p95_deg").get<double>();
  std::printf("%s (seed %llu): band RMS report %.3f / independent %.3f mm; normal p95 report %.2f / independent %.2f deg;"
              " %lld of %lld truth samples seen; unseen band RMS %.3f mm; zero set clipped %.1f of %.1f cm^2;"
              " validation %.3f (raw %.3f, noise %.3f) mm\n",
              name.c_str(), static_cast<unsigned long long>(seed), report_band * 1e3, ind.band_rms_m * 1e3,
              report_normal, ind.normal_p95_deg, vs_truth.at("measured_samples").get<long long>(),
              vs_truth.at("samples_in_box").get<long long>(),
              metrics.at("vs_truth_unseen").at("band_rms_m").is_number()
                  ? metrics.at("vs_truth_unseen").at("band_rms_m").get<double>() * 1e3
                  : NAN,
              vs_truth.at("untrusted_zero_set_area_m2").get<double>() * 1e4,
              vs_truth.at("zero_set_area_m2").get<double>() * 1e4,
              metrics.at("field").at("validation_rms_m").get<double>() * 1e3,
              metrics.at("field").at("heldout_rms_raw_m").get<double>() * 1e3,
              metrics.at("field").at("noise_estimate_m").get<double>() * 1e3);
  EXPECT_NEAR(report_band, ind.band_rms_m, std::max(0.25 * ind.band_rms_m, 0.00015));
  EXPECT_NEAR(report_normal, ind.normal_p95_deg, std::max(0.25 * ind.normal_p95_deg, 1.0));
  // Where the independent figures are within the thresholds (with a 20 % margin), the report passes them.
  const nlohmann::json& pass = metrics.at("pass");
  if (ind.band_rms_m <= 0.8e-3) {
    EXPECT_TRUE(pass.at("vs_truth.band_rms_m").get<bool>());
  }
  if (ind.normal_p95_deg <= 8.0) {
    EXPECT_TRUE(pass.at("vs_truth.normal_p95_deg").get<bool>());
  }
}

PlacedDistance Placed(const SignedDistance& sd) {
  return [sd](const Eigen::Vector3d& shift, const TriangleMesh&) { return test::Translated(sd, shift); };
}

TEST(SlowSeenTruth, ReportAgreesWithAnIndependentComputationOnASphereCap) {
  const test::Shape s = test::SphereCap();
  CheckShape(s.name, Triangulate(s), Placed(s.sd), 611);
}

TEST(SlowSeenTruth, ReportAgreesWithAnIndependentComputationOnALyingCylinder) {
  const test::Shape s = test::LyingCylinder();
  CheckShape(s.name, Triangulate(s), Placed(s.sd), 612);
}

TEST(SlowSeenTruth, ReportAgreesWithAnIndependentComputationOnATorusTop) {
  const test::Shape s = test::TorusTop();
  CheckShape(s.name, Triangulate(s), Placed(s.sd), 613);
}

TEST(SlowSeenTruth, ReportAgreesWithAnIndependentComputationOnTheScannedPart) {
  const auto real = test::RealDataDir();
  if (!real) GTEST_SKIP() << "GLIDE_REAL_DATA is not set";
  const TriangleMesh part = ReadMeshPly(*real / "rosind_training_snp_part_scan.ply");
  // No analytic shape: the placed mesh's own (test::MeshShape).
  CheckShape("scanned_part", part,
             [](const Eigen::Vector3d&, const TriangleMesh& placed) { return test::MeshShape(placed); },
             614);
}

}  // namespace
}  // namespace glide
