#include "planning/coverage_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <random>

#include <fmt/format.h>

#include "io/error.h"
#include "surface/point_grid.h"

namespace glide {
namespace {

// Geodesic edges to the reference samples within this many spacings.
constexpr double kGraphReach = 2.5;
// The reference is sampled within this distance of the seed beyond the region's reach.
constexpr double kSampleMargin = 0.02;  // [m]
// The sampler's fixed seed: the same mesh gives the same samples.
constexpr std::uint32_t kSamplerSeed = 20241;

struct ReferenceSamples {
  Eigen::Matrix3Xd points;
  Eigen::Matrix3Xd normals;
  double area_per_sample = 0.0;  // [m^2]
};

// Uniform by area over the triangles with a vertex within `reach` of `center`.
ReferenceSamples SampleReference(const MeshScene& scene, const Eigen::Vector3d& center, double reach, double spacing) {
  const TriangleMesh& mesh = scene.mesh();
  std::mt19937 rng(kSamplerSeed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> points, normals;
  double area = 0.0;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.col(mesh.triangles(0, f)), b = mesh.vertices.col(mesh.triangles(1, f)),
                          c = mesh.vertices.col(mesh.triangles(2, f));
    if ((a - center).norm() > reach && (b - center).norm() > reach && (c - center).norm() > reach) continue;
    const double tri_area = 0.5 * (b - a).cross(c - a).norm();
    area += tri_area;
    const double expected = tri_area / (spacing * spacing);
    auto count = static_cast<int>(std::floor(expected));
    if (unit(rng) < expected - count) ++count;
    for (int k = 0; k < count; ++k) {
      double u = unit(rng), v = unit(rng);
      if (u + v > 1.0) u = 1.0 - u, v = 1.0 - v;
      points.push_back(a + u * (b - a) + v * (c - a));
      normals.push_back(scene.face_normals().col(f));
    }
  }
  ReferenceSamples out;
  out.points.resize(3, static_cast<Eigen::Index>(points.size()));
  out.normals.resize(3, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) {
    out.points.col(static_cast<Eigen::Index>(i)) = points[i];
    out.normals.col(static_cast<Eigen::Index>(i)) = normals[i];
  }
  out.area_per_sample = points.empty() ? 0.0 : area / static_cast<double>(points.size());
  return out;
}

}  // namespace

CoverageMetrics MeasureCoverage(const MeshScene& reference, const SurfaceRegion& region,
                                const Eigen::Matrix3Xd& contacts, const std::vector<double>& dt,
                                const CoverageMetricsOptions& options) {
  if (static_cast<std::size_t>(contacts.cols()) != dt.size()) {
    throw InputError(fmt::format("coverage metrics: {} contact samples but {} durations", contacts.cols(), dt.size()));
  }
  if (contacts.cols() == 0) throw InputError("coverage metrics: no contact sample: the program never touched the surface");
  if (!contacts.allFinite() || !options.planned.allFinite() || !std::all_of(dt.begin(), dt.end(), [](double v) { return std::isfinite(v) && v >= 0; })) {
    throw InputError("coverage metrics: a contact sample or duration is not finite");
  }
  const double w = options.footprint_radius, h = options.sample_spacing;
  const RegionSpec& spec = region.spec();
  const Eigen::Vector3d surface_seed = region.seed() - options.tool_radius * region.seed_normal();
  const double reach = (spec.kind == RegionKind::kDisc ? spec.radius : region.max_geodesic()) + w + kSampleMargin;
  const ReferenceSamples ref = SampleReference(reference, surface_seed, reach, h);
  const auto n = static_cast<std::size_t>(ref.points.cols());
  if (n == 0) {
    throw InputError(fmt::format("coverage metrics: the reference has no surface within {:.3f} m of the region's seed",
                                 reach));
  }
  const internal::PointGrid grid(ref.points, kGraphReach * h);

  // The region on the reference: Dijkstra from the sample nearest the seed, through the samples
  // the region's rule admits.
  Eigen::Index start = 0;
  (ref.points.colwise() - surface_seed).colwise().squaredNorm().minCoeff(&start);
  const Eigen::Vector3d seed_normal = ref.normals.col(start);
  const double cos_face = std::cos(spec.face_angle_deg * std::numbers::pi / 180.0);
  const auto admits = [&](Eigen::Index i) {
    const Eigen::Vector3d x = ref.points.col(i), nrm = ref.normals.col(i);
    switch (spec.kind) {
      case RegionKind::kDisc: return !options.seen || options.seen(x);
      case RegionKind::kFace: return nrm.dot(seed_normal) >= cos_face && (!options.seen || options.seen(x));
      case RegionKind::kPolygon:
        return spec.contains(x + options.tool_radius * nrm, nrm) && (!options.seen || options.seen(x));
    }
    return false;
  };
  const double limit = spec.kind == RegionKind::kDisc ? spec.radius : std::numeric_limits<double>::infinity();
  std::vector<double> geodesic(n, std::numeric_limits<double>::infinity());
  std::vector<std::uint8_t> member(n, 0);
  using Item = std::pair<double, Eigen::Index>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  geodesic[static_cast<std::size_t>(start)] = 0.0;
  queue.emplace(0.0, start);
  while (!queue.empty()) {
    const auto [d, i] = queue.top();
    queue.pop();
    if (d > geodesic[static_cast<std::size_t>(i)] || d > limit || !admits(i)) continue;
    member[static_cast<std::size_t>(i)] = 1;
    for (Eigen::Index j : grid.Within(ref.points.col(i), kGraphReach * h)) {
      const double dj = d + (ref.points.col(j) - ref.points.col(i)).norm();
      if (dj < geodesic[static_cast<std::size_t>(j)]) {
        geodesic[static_cast<std::size_t>(j)] = dj;
        queue.emplace(dj, j);
      }
    }
  }

  // The contact samples on the reference.
  CoverageMetrics out;
  out.contact_samples = static_cast<std::size_t>(contacts.cols());
  Eigen::Matrix3Xd projected(3, contacts.cols());
  std::vector<ClosestPoint> closest;
  reference.ClosestBatch(contacts, closest);
  const Eigen::VectorXd signed_distance =
      reference.SignedDistanceBatch(options.planned.cols() > 0 ? options.planned : contacts);
  for (Eigen::Index k = 0; k < signed_distance.size(); ++k) {
    const double sd = signed_distance[k] - options.tool_radius;
    out.max_abs_distance_m = std::max(out.max_abs_distance_m, std::abs(sd));
    out.max_penetration_m = std::max(out.max_penetration_m, -sd);
  }
  std::size_t outside = 0;
  for (Eigen::Index k = 0; k < contacts.cols(); ++k) {
    projected.col(k) = closest[static_cast<std::size_t>(k)].point;
    Eigen::Index nearest = -1;
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index j : grid.Within(projected.col(k), kGraphReach * h)) {
      const double d2 = (ref.points.col(j) - projected.col(k)).squaredNorm();
      if (d2 < best) best = d2, nearest = j;
    }
    if (nearest < 0 || !member[static_cast<std::size_t>(nearest)]) ++outside;
  }
  out.outside_fraction = static_cast<double>(outside) / static_cast<double>(contacts.cols());

  // Coverage and dwell over the region's samples.
  const internal::PointGrid contact_grid(projected, w);
  std::vector<Eigen::Index> members;
  for (std::size_t i = 0; i < n; ++i) {
    if (member[i]) members.push_back(static_cast<Eigen::Index>(i));
  }
  out.region_points.resize(3, static_cast<Eigen::Index>(members.size()));
  out.dwell.resize(members.size());
  std::size_t covered = 0;
  const double footprint_area = std::numbers::pi * w * w;
  for (std::size_t m = 0; m < members.size(); ++m) {
    const Eigen::Vector3d x = ref.points.col(members[m]);
    out.region_points.col(static_cast<Eigen::Index>(m)) = x;
    double dwell = 0.0;
    const std::vector<Eigen::Index> near = contact_grid.Within(x, w);
    for (Eigen::Index k : near) dwell += dt[static_cast<std::size_t>(k)];
    if (!near.empty()) ++covered;
    out.dwell[m] = dwell / footprint_area;
  }
  out.region_area_m2 = static_cast<double>(members.size()) * ref.area_per_sample;
  if (!members.empty()) {
    out.covered_fraction = static_cast<double>(covered) / static_cast<double>(members.size());
    double sum = 0.0, sum2 = 0.0;
    for (double v : out.dwell) sum += v, sum2 += v * v;
    out.dwell_mean = sum / static_cast<double>(members.size());
    const double var = std::max(0.0, sum2 / static_cast<double>(members.size()) - out.dwell_mean * out.dwell_mean);
    out.dwell_cv = out.dwell_mean > 0.0 ? std::sqrt(var) / out.dwell_mean : 0.0;
  }
  return out;
}

}  // namespace glide
