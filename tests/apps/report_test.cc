#include "apps/report/field_report.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/synth/synth.h"
#include "io/capture.h"
#include "io/error.h"
#include "perception/perception.h"
#include "surface/mesh_scene.h"
#include "surface/reconstruction.h"
#include "io/formats.h"
#include "surface/field_model.h"
#include "tests/support/browser.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

// A field whose level sets are spheres (Gamma(r) = a exp(-r^2 / (2 R^2)) + b, slope 1 at
// r = R, zero set at R + 0.3 mm), the points of a cap of that sphere, and the sphere as truth.
struct Fixture {
  Eigen::Vector3d centre = Eigen::Vector3d(0.35, 0.0, 0.25);
  double radius = 0.05;
  DistanceField field;
  SurfaceCloud cap;
  TriangleMesh truth;

  Fixture() {
    const double a = -radius * std::exp(0.5);
    const double b = -a * std::exp(-std::pow(radius + 0.0003, 2) / (2 * radius * radius));
    TrustedRegion region;
    region.center = centre;
    region.half_extent = Eigen::Vector3d::Constant(radius + 0.03);
    field = DistanceField(Eigen::Matrix3Xd(centre), Eigen::VectorXd::Constant(1, a), radius, b, region);
    // Cap: directions within 50 degrees of +z, on a jittered polar grid, 0.3 mm noise.
    std::mt19937 rng(5);
    std::normal_distribution<double> noise(0.0, 0.0003);
    std::vector<Eigen::Vector3d> pts, nrm;
    for (double theta = 0.0; theta < 50.0 * M_PI / 180.0; theta += 0.045) {
      const int ring = std::max(1, static_cast<int>(std::round(2 * M_PI * std::sin(theta) / 0.045)));
      for (int k = 0; k < ring; ++k) {
        const double phi = 2 * M_PI * (k + 0.5 * (theta / 0.045 - std::floor(theta / 0.045))) / ring;
        const Eigen::Vector3d n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
        pts.push_back(centre + (radius + noise(rng)) * n);
        nrm.push_back(n);
      }
    }
    cap = test::CloudFromPoints(pts, nrm);
    // Truth: a UV sphere, fine enough (1.3 mm chords) that its sagitta is negligible.
    const int n_theta = 120, n_phi = 240;
    truth.vertices.resize(3, 2 + (n_theta - 1) * n_phi);
    truth.vertices.col(0) = centre + radius * Eigen::Vector3d::UnitZ();
    truth.vertices.col(1) = centre - radius * Eigen::Vector3d::UnitZ();
    for (int i = 1; i < n_theta; ++i) {
      for (int j = 0; j < n_phi; ++j) {
        const double th = M_PI * i / n_theta, ph = 2 * M_PI * j / n_phi;
        truth.vertices.col(2 + (i - 1) * n_phi + j) =
            centre + radius * Eigen::Vector3d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
      }
    }
    std::vector<Eigen::Vector3i> tris;
    auto v = [&](int i, int j) { return 2 + (i - 1) * n_phi + (j % n_phi); };
    for (int j = 0; j < n_phi; ++j) {
      tris.emplace_back(0, v(1, j), v(1, j + 1));
      tris.emplace_back(1, v(n_theta - 1, j + 1), v(n_theta - 1, j));
      for (int i = 1; i + 1 < n_theta; ++i) {
        tris.emplace_back(v(i, j), v(i + 1, j), v(i + 1, j + 1));
        tris.emplace_back(v(i, j), v(i + 1, j + 1), v(i, j + 1));
      }
    }
    truth.triangles.resize(3, static_cast<Eigen::Index>(tris.size()));
    for (std::size_t t = 0; t < tris.size(); ++t) truth.triangles.col(static_cast<Eigen::Index>(t)) = tris[t];
  }

  [[nodiscard]] report::FieldReportInputs Inputs() const {
    report::FieldReportInputs in;
    in.cloud = cap;
    in.truth = truth;
    in.field_metadata = {{"fit", {{"fit_time_s", 0.25}, {"validation", {{"rms_m", 0.0004}}}}}};
    in.metrics.surface_samples = 8000;
    in.options = {{"test", true}};
    return in;
  }
};

const Fixture& Shared() {
  static const Fixture fixture;
  return fixture;
}

void ExpectVsKeys(const nlohmann::json& vs) {
  for (const char* key : {"gamma_at_vertices_p95_m", "band_rms_m", "normal_p95_deg", "hausdorff_m", "coverage_1mm"}) {
    ASSERT_TRUE(vs.contains(key)) << key;
    EXPECT_TRUE(vs[key].is_number()) << key << " = " << vs[key];
  }
}

TEST(Report, MetricsJsonHasTheDocumentedKeysAndTheRightNumbers) {
  const Fixture& f = Shared();
  test::TempDir dir;
  const auto result = report::WriteFieldReport(dir.path() / "out", f.field, f.Inputs());
  const auto metrics = nlohmann::json::parse(test::ReadText(dir.path() / "out" / "metrics.json"));
  EXPECT_EQ(metrics, result.metrics);
  EXPECT_EQ(metrics["field"]["support_vectors"], 1);
  EXPECT_DOUBLE_EQ(metrics["field"]["fit_s"].get<double>(), 0.25);
  EXPECT_DOUBLE_EQ(metrics["field"]["validation_rms_m"].get<double>(), 0.0004);
  EXPECT_EQ(metrics["reference"]["kind"], "reconstruction");
  EXPECT_GT(metrics["reference"]["triangles"].get<int>(), 1000);
  ExpectVsKeys(metrics["vs_reference"]);
  ExpectVsKeys(metrics["vs_truth"]);
  // Against the truth sphere the zero set is 0.3 mm outside: the metrics must say so.
  EXPECT_NEAR(metrics["vs_truth"]["hausdorff_m"].get<double>(), 0.0003, 1e-4);
  EXPECT_NEAR(metrics["vs_truth"]["gamma_at_vertices_p95_m"].get<double>(), 0.0003, 1e-4);
  EXPECT_DOUBLE_EQ(metrics["vs_truth"]["coverage_1mm"].get<double>(), 1.0);
  // The reconstruction of 0.3 mm-noise points is within a fraction of a millimetre of the truth.
  EXPECT_LT(metrics["vs_reference"]["hausdorff_m"].get<double>(), 0.0015);
  EXPECT_TRUE(metrics["validated"].get<bool>());
  EXPECT_TRUE(metrics["all_pass"].get<bool>()) << metrics["pass"].dump();
  EXPECT_TRUE(metrics["provenance"].contains("version"));
  EXPECT_TRUE(metrics["provenance"].contains("commit"));
  EXPECT_EQ(metrics["provenance"]["options"]["test"], true);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "out" / "reconstruction.ply"));
}

TEST(Report, SparseContactsUseTheTruthOrSayThereIsNoReference) {
  const Fixture& f = Shared();
  report::FieldReportInputs in = f.Inputs();
  SurfaceCloud sparse;  // 60 taught contacts, no normals
  sparse.points = f.cap.points.leftCols(60);
  sparse.width = 60;
  in.cloud = sparse;
  test::TempDir dir;
  const auto with_truth = report::WriteFieldReport(dir.path() / "a", f.field, in);
  EXPECT_EQ(with_truth.metrics["reference"]["kind"], "truth");
  ExpectVsKeys(with_truth.metrics["vs_reference"]);
  EXPECT_TRUE(with_truth.validated);
  in.truth.reset();
  const auto none = report::WriteFieldReport(dir.path() / "b", f.field, in);
  EXPECT_EQ(none.metrics["reference"]["kind"], "none");
  EXPECT_TRUE(none.metrics["vs_reference"].is_null());
  EXPECT_FALSE(none.metrics.contains("vs_truth"));
  EXPECT_FALSE(none.all_pass);
  EXPECT_NE(test::ReadText(dir.path() / "b" / "report.html").find("no reference surface"), std::string::npos);
}

TEST(Report, BadInputIsAClearError) {
  const Fixture& f = Shared();
  test::TempDir dir;
  report::FieldReportInputs in = f.Inputs();
  in.cloud = SurfaceCloud{};
  EXPECT_THROW(report::WriteFieldReport(dir.path() / "x", f.field, in), InputError);
  in = f.Inputs();
  in.cloud.points.row(0).array() += 3.0;  // another frame
  EXPECT_THROW(report::WriteFieldReport(dir.path() / "y", f.field, in), InputError);
  in = f.Inputs();
  in.truth->triangles(0, 0) = 1 << 30;
  EXPECT_THROW(report::WriteFieldReport(dir.path() / "z", f.field, in), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "z" / "metrics.json"));
}

TEST(Report, MissingPlotlyIsAClearErrorAndWritesNothing) {
  const Fixture& f = Shared();
  test::TempDir dir;
  ::setenv("GLIDE_PLOTLY_JS", (dir.path() / "nope.js").c_str(), 1);
  try {
    report::WriteFieldReport(dir.path() / "out", f.field, f.Inputs());
    ADD_FAILURE() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("GLIDE_PLOTLY_JS"), std::string::npos) << e.what();
  }
  ::unsetenv("GLIDE_PLOTLY_JS");
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "out" / "metrics.json"));
}

TEST(Report, RendersInHeadlessChromiumWithoutErrors) {
  if (!test::ChromiumInstalled()) GTEST_SKIP() << "chromium is not installed (scripts/test installs it)";
  const Fixture& f = Shared();
  test::TempDir dir;
  report::FieldReportInputs in = f.Inputs();
  report::PlotSpec extra;  // a plot added by a later stage, through the same builder
  extra.id = "extra";
  extra.title = "extra";
  extra.data = nlohmann::json::array({{{"type", "scatter"}, {"x", {1, 2, 3}}, {"y", {2, 1, 3}}}});
  in.extra_plots.push_back(extra);
  const auto result = report::WriteFieldReport(dir.path() / "out", f.field, in);
  const auto html_path = dir.path() / "out" / "report.html";
  const std::string html = test::ReadText(html_path);
  EXPECT_GT(html.size(), 4'000'000u);  // plotly.js is inlined
  EXPECT_EQ(html.find("<script src="), std::string::npos);

  const std::string dom = test::StripScripts(test::DumpDom(html_path, dir));
  test::ExpectReportRendered(dom, {"view3d", "slice", "hist_band", "hist_vertices", "hist_normals", "extra"}, {"view3d"});
  // The metric table lists every thresholded metric with its verdict.
  EXPECT_NE(dom.find("vs_truth.hausdorff_m"), std::string::npos);
  EXPECT_NE(dom.find("class=\"pass\""), std::string::npos);
}

TEST(Report, CliWritesTheReportAndMapsBadInputToExit2) {
  const Fixture& f = Shared();
  test::TempDir dir;
  FieldFit fit;
  fit.field = f.field;
  fit.options = {{"seed", 1}};
  WriteFieldModel(dir / "model.json", fit);
  WriteCloud(dir / "cloud.ply", f.cap);
  WriteMeshPly(dir / "truth.ply", f.truth);
  const auto ok = test::RunGlide({"report", "--model", (dir / "model.json").string(), "--cloud",
                                  (dir / "cloud.ply").string(), "--truth", (dir / "truth.ply").string(), "--out",
                                  (dir / "out").string(), "--samples", "4000"});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const auto metrics = nlohmann::json::parse(test::ReadText(dir / "out" / "metrics.json"));
  EXPECT_EQ(metrics["reference"]["kind"], "reconstruction");
  ExpectVsKeys(metrics["vs_truth"]);
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "report.html"));
  // A cloud in another frame: exit 2 with a one-line message naming both inputs.
  SurfaceCloud moved = f.cap;
  moved.points.row(2).array() += 5.0;
  WriteCloud(dir / "moved.ply", moved);
  const auto bad = test::RunGlide({"report", "--model", (dir / "model.json").string(), "--cloud",
                                   (dir / "moved.ply").string(), "--out", (dir / "bad").string()});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_NE(bad.err.find("moved.ply"), std::string::npos) << bad.err;
  const auto missing = test::RunGlide({"report", "--model", (dir / "nope.json").string(), "--cloud",
                                       (dir / "cloud.ply").string(), "--out", (dir / "bad").string()});
  EXPECT_EQ(missing.exit_code, 2) << missing.err;
}

// The reconstruction checked end to end: a `glide synth` capture (the mirror scene), through
// perception, reconstructed within 2 mm (mean) of truth.ply with no flipped faces.
TEST(Report, ReconstructionOfASynthCaptureMatchesTruth) {
  synth::SynthOptions options;
  options.scene = "mirror";
  options.seed = 7;
  const synth::SynthCapture capture = synth::Synthesize(options);
  test::TempDir dir;
  synth::WriteCapture(dir / "capture", capture, true);
  const Capture read = ReadCapture(dir / "capture");
  ASSERT_TRUE(read.truth.has_value());
  const PerceptionResult perceived = PerceiveCapture(read, PerceptionOptions{});
  const Reconstruction r = ReconstructSurface(perceived.cloud, {}, "mirror capture");
  const MeshScene truth(*read.truth, "truth.ply");
  double sum = 0.0;
  int flipped = 0;
  const TriangleMesh& mesh = r.mesh;
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) sum += truth.Closest(mesh.vertices.col(v)).distance;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, f)), b = mesh.vertices.col(mesh.triangles(1, f)),
                          c = mesh.vertices.col(mesh.triangles(2, f));
    const ClosestPoint cp = truth.Closest((a + b + c) / 3.0);
    sum += cp.distance;
    if ((b - a).cross(c - a).dot(cp.pseudo_normal) < 0.0) ++flipped;
  }
  const double mean = sum / static_cast<double>(mesh.vertices.cols() + mesh.triangles.cols());
  std::printf("synth mirror: %ld points -> %ld faces, spacing %.2f mm, noise %.2f mm, k %d, mean to truth %.3f mm, "
              "flipped %d, folds removed %d\n",
              static_cast<long>(perceived.cloud.size()), static_cast<long>(mesh.triangles.cols()),
              r.average_spacing_m * 1e3, r.noise_estimate_m * 1e3, r.smoothing_neighbors, mean * 1e3, flipped,
              r.folded_faces_removed);
  EXPECT_GT(mesh.triangles.cols(), perceived.cloud.size());
  EXPECT_LT(mean, 0.002);
  EXPECT_EQ(flipped, 0);
  EXPECT_EQ(r.flipped_faces, 0);
}

TEST(Report, CliReconstructWritesAMeshAndRejectsBadInput) {
  const Fixture& f = Shared();
  test::TempDir dir;
  WriteCloud(dir / "cap.ply", f.cap);
  const auto ok = test::RunGlide({"reconstruct", (dir / "cap.ply").string(), "--out", (dir / "mesh.ply").string()});
  ASSERT_EQ(ok.exit_code, 0) << ok.err;
  const TriangleMesh mesh = ReadMeshPly(dir / "mesh.ply");
  EXPECT_GT(mesh.triangles.cols(), f.cap.size());
  SurfaceCloud few = f.cap;
  few.points = f.cap.points.leftCols(5);
  few.normals = f.cap.normals.leftCols(5);
  few.width = 5;
  WriteCloud(dir / "few.ply", few);
  const auto bad = test::RunGlide({"reconstruct", (dir / "few.ply").string(), "--out", (dir / "bad.ply").string()});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
  EXPECT_NE(bad.err.find("few.ply"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "bad.ply"));
}

}  // namespace
}  // namespace glide
