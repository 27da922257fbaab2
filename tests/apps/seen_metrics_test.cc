// The report judges what the capture saw: on captures of shapes nothing here was tuned on
// (a sphere cap, a capped cylinder lying on the table, the upper half of a torus, rendered with
// `glide synth --mesh`, and the scanned part of the real data), `glide report`'s vs_truth
// agrees with an independent computation of the same quantities, and passes its thresholds
// where that computation says the field is within them.
//
// The independent computation uses none of the report's code: its own area-uniform samples of
// the truth, kept where the camera's ray reaches them first, the depth frame has a reading
// there within 5 mm of them, the view is at most 75 deg oblique, they are at least 1 cm above
// the table (the band perception removes with it) and a perceived point lies within 5 mm
// (perception kept that part); Gamma at p + t n, t uniform in [-5, 5] mm, against the shape's
// analytic signed distance (the mesh's own for the scanned part), and grad Gamma against the
// analytic normal where the surface is smooth (the normal 4 mm away in eight tangent
// directions, found by projecting onto the surface along the distance's gradient, within
// 15 deg of the sample's). Named *Slow*: four fits.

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
#include "tests/support/test_support.h"

namespace glide {
namespace {

namespace fs = std::filesystem;

using test::GradientOf;
using test::Normal;
using test::SignedDistance;
using test::Triangulate;

struct Independent {
  double band_rms_m = 0.0;
  double normal_p95_deg = 0.0;
  std::size_t samples = 0;
};

double P95(std::vector<double> v) {
  const auto rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(v.size()))) - 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(rank), v.end());
  return v[rank];
}

// Whether the surface is smooth at p (normal n): see the file comment.
bool SmoothAt(const SignedDistance& sd, const Normal& normal, const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
  const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0;
    Eigen::Vector3d q = p + 0.004 * (std::cos(a) * t1 + std::sin(a) * t2);
    for (int step = 0; step < 3; ++step) q -= sd(q) * normal(q);
    if (normal(q).dot(n) < std::cos(15.0 * M_PI / 180.0)) return false;
  }
  return true;
}

// The independent computation (see the file comment). `sd` and `normal` are in the capture's
// base frame.
Independent ComputeIndependently(const fs::path& capture_dir, const DistanceField& field, const SurfaceCloud& cloud,
                                 const SignedDistance& sd, const Normal& normal, std::uint64_t seed) {
  const Capture capture = ReadCapture(capture_dir);
  const TriangleMesh& truth = *capture.truth;
  const MeshScene scene(truth, "truth");
  const Eigen::Isometry3d T_base_camera = capture.T_base_camera.value_or(Eigen::Isometry3d::Identity());
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  const Eigen::Vector3d centre = T_base_camera.translation();
  std::vector<double> areas;
  for (Eigen::Index f = 0; f < truth.triangles.cols(); ++f) {
    const auto t = truth.triangles.col(f);
    areas.push_back(0.5 * (truth.vertices.col(t(1)) - truth.vertices.col(t(0)))
                              .cross(truth.vertices.col(t(2)) - truth.vertices.col(t(0)))
                              .norm());
  }
  std::mt19937_64 rng(seed);
  std::discrete_distribution<Eigen::Index> pick(areas.begin(), areas.end());
  std::uniform_real_distribution<double> unit(0.0, 1.0), offset(-0.005, 0.005);
  std::vector<double> band, angles;
  Independent out;
  for (int k = 0; k < 20000; ++k) {
    const auto t = truth.triangles.col(pick(rng));
    const double r1 = std::sqrt(unit(rng)), r2 = unit(rng);
    const Eigen::Vector3d p = (1.0 - r1) * truth.vertices.col(t(0)) + r1 * (1.0 - r2) * truth.vertices.col(t(1)) +
                              r1 * r2 * truth.vertices.col(t(2));
    if (p.z() < 0.01) continue;  // the table band
    const Eigen::Vector3d n = normal(p);
    const Eigen::Vector3d to = p - centre;
    const double range = to.norm();
    if (n.dot(-to / range) < std::cos(75.0 * M_PI / 180.0)) continue;  // oblique or facing away
    if (scene.Occluded(centre, to / range, 0.0, range - 0.002)) continue;
    const Eigen::Vector3d p_camera = T_camera_base * p;
    const Eigen::Vector2d uv = ProjectPoint(capture.camera, p_camera);
    const long u = std::lround(uv.x()), v = std::lround(uv.y());
    if (u < 0 || v < 0 || u >= capture.depth.width || v >= capture.depth.height) continue;
    const int reading = capture.depth.at(static_cast<int>(u), static_cast<int>(v));
    if (reading == 0 || std::abs(reading * capture.camera.depth_scale + capture.camera.depth_offset_m - p_camera.z()) > 0.005) {
      continue;
    }
    if ((cloud.points.colwise() - p).colwise().squaredNorm().minCoeff() > 0.005 * 0.005) continue;
    ++out.samples;
    const Eigen::Vector3d q = p + offset(rng) * n;
    band.push_back(field.Gamma(q) - sd(q));
    if (SmoothAt(sd, normal, p, n)) {
      angles.push_back(std::acos(std::clamp(field.Evaluate(p).normal.dot(n), -1.0, 1.0)) * 180.0 / M_PI);
    }
  }
  double sum = 0.0;
  for (double e : band) sum += e * e;
  out.band_rms_m = band.empty() ? NAN : std::sqrt(sum / static_cast<double>(band.size()));
  out.normal_p95_deg = angles.empty() ? NAN : P95(angles);
  return out;
}

// synth --mesh, perceive, fit (auto, the defaults) and report through the CLI; then the
// independent computation and the comparison.
// The shape as placed in the base frame: its signed distance and its outward normal.
struct PlacedShape {
  SignedDistance sd;
  Normal normal;
};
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
  const SignedDistance& sd = placed.sd;
  const Normal& normal = placed.normal;
  const FieldModel model = ReadFieldModel(dir / "field.model");
  const Independent ind =
      ComputeIndependently(capture, model.field, ReadCloud(dir / "cloud.ply"), sd, normal, seed + 1000);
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
  if (ind.band_rms_m <= 0.8e-3) EXPECT_TRUE(pass.at("vs_truth.band_rms_m").get<bool>());
  if (ind.normal_p95_deg <= 8.0) EXPECT_TRUE(pass.at("vs_truth.normal_p95_deg").get<bool>());
}

PlacedDistance Placed(const SignedDistance& sd) {
  return [sd](const Eigen::Vector3d& shift, const TriangleMesh&) {
    const SignedDistance moved = [sd, shift](const Eigen::Vector3d& p) { return sd(p - shift); };
    return PlacedShape{moved, [moved](const Eigen::Vector3d& p) { return GradientOf(moved, p); }};
  };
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
  // No analytic shape: the placed mesh's own signed distance (Embree, pseudo-normals) and its
  // normal interpolated from area-weighted vertex normals at the closest point (a scan's face
  // normals are rough; the interpolated normal is the surface's).
  CheckShape("scanned_part", part,
             [](const Eigen::Vector3d&, const TriangleMesh& placed) {
               auto scene = std::make_shared<MeshScene>(placed, "placed scanned part");
               auto vertex_normals = std::make_shared<Eigen::Matrix3Xd>(Eigen::Matrix3Xd::Zero(3, placed.vertices.cols()));
               for (Eigen::Index f = 0; f < placed.triangles.cols(); ++f) {
                 const auto t = placed.triangles.col(f);
                 const Eigen::Vector3d n = (placed.vertices.col(t(1)) - placed.vertices.col(t(0)))
                                               .cross(placed.vertices.col(t(2)) - placed.vertices.col(t(0)));
                 for (int c = 0; c < 3; ++c) vertex_normals->col(t(c)) += n;
               }
               vertex_normals->colwise().normalize();
               const SignedDistance sd = [scene](const Eigen::Vector3d& p) { return scene->SignedDistance(p); };
               const Normal normal = [scene, vertex_normals](const Eigen::Vector3d& p) {
                 const ClosestPoint cp = scene->Closest(p);
                 const TriangleMesh& m = scene->mesh();
                 const auto t = m.triangles.col(cp.triangle);
                 const Eigen::Vector3d a = m.vertices.col(t(0)), b = m.vertices.col(t(1)), c = m.vertices.col(t(2));
                 // Barycentric coordinates of the closest point.
                 const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = cp.point - a;
                 const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
                 const double den = d00 * d11 - d01 * d01;
                 const double wb = (d11 * d20 - d01 * d21) / den, wc = (d00 * d21 - d01 * d20) / den;
                 return Eigen::Vector3d(((1.0 - wb - wc) * vertex_normals->col(t(0)) + wb * vertex_normals->col(t(1)) +
                                         wc * vertex_normals->col(t(2)))
                                            .normalized());
               };
               return PlacedShape{sd, normal};
             },
             614);
}

}  // namespace
}  // namespace glide
