#include "surface/field_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/level_set.h"
#include "surface/svr_fit.h"

namespace glide {
namespace {

constexpr double kAgree = 1e-4;  // [m] metrics must agree with the analytic answer to 0.1 mm

// Unit icosahedron subdivided `levels` times, projected onto a sphere (outward winding).
TriangleMesh Icosphere(const Eigen::Vector3d& centre, double radius, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& tri : f) {
      const int ab = midpoint(tri(0), tri(1)), bc = midpoint(tri(1), tri(2)), ca = midpoint(tri(2), tri(0));
      next.emplace_back(tri(0), ab, ca);
      next.emplace_back(tri(1), bc, ab);
      next.emplace_back(tri(2), ca, bc);
      next.emplace_back(ab, bc, ca);
    }
    f = std::move(next);
  }
  TriangleMesh mesh;
  mesh.vertices.resize(3, static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) mesh.vertices.col(static_cast<Eigen::Index>(i)) = centre + radius * v[i];
  mesh.triangles.resize(3, static_cast<Eigen::Index>(f.size()));
  for (std::size_t i = 0; i < f.size(); ++i) mesh.triangles.col(static_cast<Eigen::Index>(i)) = f[i];
  return mesh;
}

SurfaceCloud CloudOf(const Eigen::Matrix3Xd& points) {
  SurfaceCloud cloud;
  cloud.points = points;
  cloud.width = static_cast<int>(points.cols());
  return cloud;
}

// A field whose level sets are spheres: Gamma(r) = a exp(-r^2 / (2 R^2)) + b, with
// dGamma/dr = 1 at r = R and its zero set at r = R + delta. Its error against the sphere of
// radius R, Gamma(r) - (r - R), is known in closed form.
struct SphereField {
  Eigen::Vector3d centre = Eigen::Vector3d(0.1, -0.05, 0.3);
  double radius = 0.05;
  double delta = 0.0005;
  double a = -radius * std::exp(0.5);
  double b = 0.0;
  explicit SphereField(double zero_offset) : delta(zero_offset) {
    b = -a * std::exp(-std::pow(radius + delta, 2) / (2 * radius * radius));
  }
  [[nodiscard]] double Gamma(double r) const { return a * std::exp(-r * r / (2 * radius * radius)) + b; }
  [[nodiscard]] DistanceField Field() const {
    TrustedRegion region;
    region.center = centre;
    region.half_extent = Eigen::Vector3d::Constant(radius + 0.03);
    return DistanceField(Eigen::Matrix3Xd(centre), Eigen::VectorXd::Constant(1, a), radius, b, region);
  }
};

TEST(FieldMetrics, SphereFieldAgreesWithAnalyticError) {
  const SphereField truth(0.0005);
  const DistanceField field = truth.Field();
  const TriangleMesh sphere = Icosphere(truth.centre, truth.radius, 5);  // 20,480 faces, edges ~1.7 mm
  const MeshScene scene(sphere, "sphere");
  const Eigen::AlignedBox3d box = MetricsBox(CloudOf(sphere.vertices), field, 0.01);
  FieldMetricsOptions options;
  options.band_m = 0.005;
  options.grid_step_m = 0.0015;
  const FieldMetrics m = ComputeFieldMetrics(field, scene, box, options);

  // Analytic: Gamma on the sphere is Gamma(R) everywhere.
  const double g_r = truth.Gamma(truth.radius);
  EXPECT_NEAR(m.gamma_at_vertices.p95_abs, std::abs(g_r), kAgree);
  EXPECT_NEAR(m.gamma_at_vertices.mean, g_r, kAgree);
  EXPECT_EQ(m.gamma_at_vertices.count, sphere.vertices.cols());

  // Analytic band statistics: e(t) = Gamma(R + t) - t, t uniform in [-band, band].
  std::vector<double> e;
  for (int i = 0; i <= 100000; ++i) {
    const double t = -options.band_m + 2 * options.band_m * i / 100000.0;
    e.push_back(truth.Gamma(truth.radius + t) - t);
  }
  const ErrorSummary analytic = Summarize(e);
  EXPECT_NEAR(m.band.mean, analytic.mean, kAgree);
  EXPECT_NEAR(m.band.rms, analytic.rms, kAgree);
  EXPECT_NEAR(m.band.p95_abs, analytic.p95_abs, kAgree);
  EXPECT_NEAR(m.band.max_abs, analytic.max_abs, kAgree);
  EXPECT_GT(m.band.count, options.surface_samples / 2);

  // The zero set is the sphere of radius R + delta: both directions delta, all covered.
  EXPECT_GT(m.zero_set.triangles.cols(), 1000);
  EXPECT_NEAR(m.hausdorff_m, truth.delta, kAgree);
  EXPECT_NEAR(m.mean_distance_m, truth.delta, kAgree);
  EXPECT_NEAR(m.zero_to_reference.mean, truth.delta, kAgree);
  EXPECT_NEAR(m.reference_to_zero.mean, truth.delta, kAgree);
  EXPECT_DOUBLE_EQ(m.coverage, 1.0);
  // Radial gradient: the only angle error is the mesh's own (interpolated normals).
  EXPECT_LT(m.normal_deg.p95_abs, 0.2);
  std::printf("sphere: band rms %.4f mm (analytic %.4f), hausdorff %.4f mm (analytic %.4f), normal p95 %.3f deg\n",
              m.band.rms * 1e3, analytic.rms * 1e3, m.hausdorff_m * 1e3, truth.delta * 1e3, m.normal_deg.p95_abs);
}

TEST(FieldMetrics, CoverageDropsWhenTheZeroSetIsTwoMillimetresOff) {
  const SphereField truth(0.002);
  const TriangleMesh sphere = Icosphere(truth.centre, truth.radius, 4);
  const MeshScene scene(sphere, "sphere");
  const DistanceField field = truth.Field();
  FieldMetricsOptions options;
  options.grid_step_m = 0.002;
  options.surface_samples = 5000;
  const FieldMetrics m =
      ComputeFieldMetrics(field, scene, MetricsBox(CloudOf(sphere.vertices), field, 0.01), options);
  EXPECT_DOUBLE_EQ(m.coverage, 0.0);
  EXPECT_NEAR(m.hausdorff_m, 0.002, 2e-4);  // level-4 sphere: chords 3.4 mm, sagitta ~0.03 mm
}

// A plane patch tilted in x, as a grid mesh: z = z0 + s x over [-h, h]^2.
struct TiltedPlane {
  double z0 = 0.3, slope = 0.1, half = 0.08;
  [[nodiscard]] Eigen::Vector3d Normal() const { return Eigen::Vector3d(-slope, 0, 1).normalized(); }
  [[nodiscard]] double Distance(const Eigen::Vector3d& p) const { return Normal().dot(p - Eigen::Vector3d(0, 0, z0)); }
  [[nodiscard]] Eigen::Vector3d At(double x, double y) const { return {x, y, z0 + slope * x}; }
  [[nodiscard]] bool Over(const Eigen::Vector3d& p) const {  // projects into the footprint
    const Eigen::Vector3d q = p - Distance(p) * Normal();
    return std::abs(q.x()) < half && std::abs(q.y()) < half;
  }
  [[nodiscard]] TriangleMesh Mesh(int n) const {
    TriangleMesh m;
    m.vertices.resize(3, (n + 1) * (n + 1));
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) m.vertices.col(j * (n + 1) + i) = At(-half + 2 * half * i / n, -half + 2 * half * j / n);
    }
    m.triangles.resize(3, 2 * n * n);
    int f = 0;
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const int v = j * (n + 1) + i;
        m.triangles.col(f++) = Eigen::Vector3i(v, v + 1, v + n + 2);
        m.triangles.col(f++) = Eigen::Vector3i(v, v + n + 2, v + n + 1);
      }
    }
    return m;
  }
};

TEST(FieldMetrics, FittedPlaneFieldAgreesWithAnalyticError) {
  const TiltedPlane plane;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::uniform_real_distribution<double> uv(-plane.half, plane.half);
  SurfaceCloud cloud;
  const int n = 900;
  cloud.points.resize(3, n);
  cloud.normals.resize(3, n);
  for (int i = 0; i < n; ++i) {
    cloud.points.col(i) = plane.At(uv(rng), uv(rng)) + Eigen::Vector3d(0, 0, noise(rng));
    cloud.normals.col(i) = plane.Normal();
  }
  cloud.width = n;
  FitOptions fit_options;
  fit_options.preset = FieldPreset::kPaper;  // one fit with the parameters below, no search
  fit_options.sigma = 0.1;
  fit_options.C = 10.0;
  fit_options.epsilon = 0.002;
  fit_options.offsets = {0.01};
  const FieldFit fit = FitDistanceField(cloud, fit_options, "plane");
  const DistanceField& field = fit.field;

  const TriangleMesh mesh = plane.Mesh(80);  // 2 mm cells
  const MeshScene scene(mesh, "plane");
  const Eigen::AlignedBox3d box = MetricsBox(cloud, field, 0.01);
  FieldMetricsOptions options;
  const FieldMetrics m = ComputeFieldMetrics(field, scene, box, options);

  // Analytic counterparts on independent samples of the true plane (its distance is exact).
  std::uniform_real_distribution<double> band(-options.band_m, options.band_m);
  std::vector<double> on_surface, band_error;
  for (int i = 0; i < 20000; ++i) {
    const Eigen::Vector3d p = plane.At(uv(rng), uv(rng));
    on_surface.push_back(field.Gamma(p));
    const double t = band(rng);
    band_error.push_back(field.Gamma(p + t * plane.Normal()) - t);
  }
  const ErrorSummary at_surface = Summarize(on_surface);
  const ErrorSummary in_band = Summarize(band_error);
  EXPECT_NEAR(m.gamma_at_vertices.p95_abs, at_surface.p95_abs, kAgree);
  EXPECT_NEAR(m.band.mean, in_band.mean, kAgree);
  EXPECT_NEAR(m.band.rms, in_band.rms, kAgree);
  EXPECT_NEAR(m.band.p95_abs, in_band.p95_abs, kAgree);
  // Zero set over the footprint: area-weighted mean and max of the exact distance.
  double area_sum = 0, weighted = 0, max_d = 0;
  for (Eigen::Index f = 0; f < m.zero_set.triangles.cols(); ++f) {
    const auto t = m.zero_set.triangles.col(f);
    const Eigen::Vector3d a = m.zero_set.vertices.col(t(0)), b = m.zero_set.vertices.col(t(1)),
                          c = m.zero_set.vertices.col(t(2));
    const Eigen::Vector3d centroid = (a + b + c) / 3.0;
    if (!plane.Over(centroid)) continue;
    const double area = 0.5 * (b - a).cross(c - a).norm();
    area_sum += area;
    weighted += area * std::abs(plane.Distance(centroid));  // exact: |distance| is linear on a face
    for (const auto* v : {&a, &b, &c}) max_d = std::max(max_d, std::abs(plane.Distance(*v)));
  }
  ASSERT_GT(area_sum, 0.0);
  EXPECT_NEAR(m.zero_to_reference.mean, weighted / area_sum, kAgree);
  EXPECT_NEAR(m.zero_to_reference.max_abs, max_d, kAgree);
  EXPECT_GT(m.coverage, 0.5);
  std::printf("fitted plane: %ld SV, band rms %.4f mm (analytic %.4f), zero->ref mean %.4f mm (analytic %.4f), "
              "max %.4f (analytic %.4f), hausdorff %.4f mm, coverage %.3f, normal p95 %.2f deg\n",
              static_cast<long>(field.size()), m.band.rms * 1e3, in_band.rms * 1e3, m.zero_to_reference.mean * 1e3,
              weighted / area_sum * 1e3, m.zero_to_reference.max_abs * 1e3, max_d * 1e3, m.hausdorff_m * 1e3,
              m.coverage, m.normal_deg.p95_abs);
}

TEST(FieldMetrics, LevelSetOfALinearFunctionIsExactAndOutwardWound) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.3, 1.0).normalized();
  const TriangleMesh mesh = ExtractLevelSet(
      [&](const Eigen::Matrix3Xd& x, Eigen::VectorXd& v) { v = (n.transpose() * x).transpose().array() - 0.01; },
      Eigen::AlignedBox3d(Eigen::Vector3d(-0.05, -0.05, -0.05), Eigen::Vector3d(0.05, 0.05, 0.05)), 0.004);
  ASSERT_GT(mesh.triangles.cols(), 100);
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) EXPECT_NEAR(n.dot(mesh.vertices.col(v)), 0.01, 1e-12);
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const auto t = mesh.triangles.col(f);
    const Eigen::Vector3d fn = (mesh.vertices.col(t(1)) - mesh.vertices.col(t(0)))
                                   .cross(mesh.vertices.col(t(2)) - mesh.vertices.col(t(0)));
    ASSERT_GT(fn.dot(n), 0.0) << "face " << f;
  }
  // Welded: a plane cut through a grid is a connected sheet (each interior edge shared twice).
  std::map<std::pair<int, int>, int> edges;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    for (int e = 0; e < 3; ++e) ++edges[std::minmax(mesh.triangles(e, f), mesh.triangles((e + 1) % 3, f))];
  }
  int border = 0;
  for (const auto& [edge, count] : edges) {
    EXPECT_LE(count, 2);
    border += count == 1 ? 1 : 0;
  }
  EXPECT_LT(border, static_cast<int>(edges.size()) / 5);
  EXPECT_THROW(ExtractLevelSet([](const Eigen::Matrix3Xd& x, Eigen::VectorXd& v) { v.setZero(x.cols()); },
                               Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones()), 0.0),
               InputError);
}

TEST(FieldMetrics, BadInputIsAClearError) {
  const SphereField truth(0.0005);
  const DistanceField field = truth.Field();
  const TriangleMesh sphere = Icosphere(truth.centre, truth.radius, 2);
  // Empty cloud.
  EXPECT_THROW(MetricsBox(SurfaceCloud{}, field, 0.01), InputError);
  // Model and cloud in different frames (the cloud 2 m away).
  const Eigen::Matrix3Xd far = sphere.vertices.colwise() + Eigen::Vector3d(2.0, 0, 0);
  try {
    MetricsBox(CloudOf(far), field, 0.01, "far.pcd", "model.json");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("do not overlap"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("far.pcd"), std::string::npos) << e.what();
  }
  // Reference mesh elsewhere.
  TriangleMesh moved = sphere;
  moved.vertices = far;
  const MeshScene moved_scene(moved, "moved.ply");
  const Eigen::AlignedBox3d box = MetricsBox(CloudOf(sphere.vertices), field, 0.01);
  EXPECT_THROW(ComputeFieldMetrics(field, moved_scene, box, {}, "moved.ply"), InputError);
  // Meshes with NaN vertices or out-of-range indices (rejected by the scene the metrics need).
  TriangleMesh with_nan = sphere;
  with_nan.vertices(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(MeshScene(with_nan, "nan.ply"), InputError);
  TriangleMesh bad_index = sphere;
  bad_index.triangles(2, 5) = static_cast<int>(sphere.vertices.cols());
  EXPECT_THROW(MeshScene(bad_index, "index.ply"), InputError);
  // An empty field.
  EXPECT_THROW(MetricsBox(CloudOf(sphere.vertices), DistanceField{}, 0.01), InputError);
}

}  // namespace
}  // namespace glide
