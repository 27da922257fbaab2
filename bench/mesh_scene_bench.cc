// MeshScene throughput on a ~100k-triangle UV sphere (r = 0.1 m): closest-point queries
// (single, with and without a start radius, and batched) and rays (single and 16-wide batch).
// items_per_second is queries or rays per second. BM_ClosestPlainRtcPointQuery is the
// baseline for BM_ClosestSingle: the same queries through a plain Embree scene (default
// build settings) and a minimal closest-point callback written here (float, point only: no
// feature, no normals).

#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "io/floating_point.h"
#include "surface/mesh_scene.h"

namespace {

constexpr double kRadius = 0.1;

glide::TriangleMesh Sphere(int n_lat, int n_lon) {
  glide::TriangleMesh mesh;
  const int n_vertices = 2 + (n_lat - 1) * n_lon;
  mesh.vertices.resize(3, n_vertices);
  mesh.vertices.col(0) = Eigen::Vector3d(0, 0, kRadius);
  for (int i = 1; i < n_lat; ++i) {
    for (int j = 0; j < n_lon; ++j) {
      const double theta = std::numbers::pi * i / n_lat, phi = 2 * std::numbers::pi * j / n_lon;
      mesh.vertices.col(1 + (i - 1) * n_lon + j) =
          kRadius * Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
    }
  }
  mesh.vertices.col(n_vertices - 1) = Eigen::Vector3d(0, 0, -kRadius);
  auto ring = [&](int i, int j) { return 1 + (i - 1) * n_lon + (j % n_lon); };
  std::vector<Eigen::Vector3i> faces;
  for (int j = 0; j < n_lon; ++j) faces.emplace_back(0, ring(1, j), ring(1, j + 1));
  for (int i = 1; i < n_lat - 1; ++i) {
    for (int j = 0; j < n_lon; ++j) {
      faces.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      faces.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  }
  for (int j = 0; j < n_lon; ++j) faces.emplace_back(n_vertices - 1, ring(n_lat - 1, j + 1), ring(n_lat - 1, j));
  mesh.triangles.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t f = 0; f < faces.size(); ++f) mesh.triangles.col(static_cast<Eigen::Index>(f)) = faces[f];
  return mesh;
}

const glide::MeshScene& Scene() {
  static const glide::MeshScene scene(Sphere(224, 224), "bench sphere");  // 99,904 triangles
  return scene;
}

/// Points within +/- 2 cm of the sphere's surface.
Eigen::Matrix3Xd NearSurfacePoints(int n) {
  std::mt19937 rng(1);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> offset(-0.02, 0.02);
  Eigen::Matrix3Xd points(3, n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    points.col(i) = (kRadius + offset(rng)) * d;
  }
  return points;
}

void BM_ClosestSingle(benchmark::State& state) {
  const auto& scene = Scene();
  const Eigen::Matrix3Xd points = NearSurfacePoints(4096);
  const double max_radius = state.range(0) > 0 ? state.range(0) * 1e-3 : 1e30;  // [mm] -> m; 0 = unbounded
  Eigen::Index i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(scene.Closest(points.col(i), max_radius));
    i = (i + 1) % points.cols();
  }
  state.counters["triangles"] = static_cast<double>(scene.mesh().triangles.cols());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ClosestSingle)->Arg(25)->Arg(0);

// A plain Embree scene of the same sphere: float vertices, default flags and build quality.
struct PlainScene {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<float> vertices;       // 3 per vertex
  std::vector<unsigned> triangles;   // 3 per triangle
  PlainScene() {
    const glide::TriangleMesh& mesh = Scene().mesh();
    vertices.resize(3 * static_cast<std::size_t>(mesh.vertices.cols()));
    for (Eigen::Index i = 0; i < mesh.vertices.cols(); ++i) {
      for (int k = 0; k < 3; ++k) vertices[3 * i + k] = static_cast<float>(mesh.vertices(k, i));
    }
    triangles.resize(3 * static_cast<std::size_t>(mesh.triangles.cols()));
    for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
      for (int k = 0; k < 3; ++k) triangles[3 * f + k] = static_cast<unsigned>(mesh.triangles(k, f));
    }
    device = rtcNewDevice(nullptr);
    scene = rtcNewScene(device);
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), vertices.size() / 3));
    auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                             3 * sizeof(unsigned), triangles.size() / 3));
    std::copy(vertices.begin(), vertices.end(), v);
    std::copy(triangles.begin(), triangles.end(), t);
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene, geometry);
    rtcReleaseGeometry(geometry);
    rtcCommitScene(scene);
  }
  ~PlainScene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
  }
};

// Closest point on triangle (a, b, c) to p (Ericson 5.1.5), float.
Eigen::Vector3f PlainClosestOnTriangle(const Eigen::Vector3f& p, const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                                       const Eigen::Vector3f& c) {
  const Eigen::Vector3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0f && d2 <= 0.0f) return a;
  const Eigen::Vector3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0f && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0f && d1 >= 0.0f && d3 <= 0.0f) return a + (d1 / (d1 - d3)) * ab;
  const Eigen::Vector3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0f && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0f && d2 >= 0.0f && d6 <= 0.0f) return a + (d2 / (d2 - d6)) * ac;
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0.0f && (d4 - d3) >= 0.0f && (d5 - d6) >= 0.0f) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const float denom = 1.0f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

struct PlainQuery {
  const PlainScene* scene = nullptr;
  Eigen::Vector3f p = Eigen::Vector3f::Zero();
  Eigen::Vector3f closest = Eigen::Vector3f::Zero();
  float best_squared = std::numeric_limits<float>::infinity();
  unsigned triangle = RTC_INVALID_GEOMETRY_ID;
};

bool PlainClosestCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<PlainQuery*>(args->userPtr);
  const unsigned* t = &q->scene->triangles[3 * static_cast<std::size_t>(args->primID)];
  const float* v = q->scene->vertices.data();
  const Eigen::Vector3f x = PlainClosestOnTriangle(q->p, Eigen::Map<const Eigen::Vector3f>(v + 3 * t[0]),
                                                   Eigen::Map<const Eigen::Vector3f>(v + 3 * t[1]),
                                                   Eigen::Map<const Eigen::Vector3f>(v + 3 * t[2]));
  const float squared = (x - q->p).squaredNorm();
  if (squared < q->best_squared) {
    q->best_squared = squared;
    q->closest = x;
    q->triangle = args->primID;
    args->query->radius = std::sqrt(squared);
    return true;
  }
  return false;
}

void BM_ClosestPlainRtcPointQuery(benchmark::State& state) {
  static const PlainScene plain;
  const Eigen::Matrix3Xf points = NearSurfacePoints(4096).cast<float>();
  const float max_radius = static_cast<float>(state.range(0)) * 1e-3f;  // [mm] -> m
  // FTZ/DAZ for the whole run, as Embree asks (MeshScene sets and restores it per query).
  const glide::ScopedFlushToZero flush_to_zero;
  Eigen::Index i = 0;
  long long found = 0;
  for (auto _ : state) {
    PlainQuery q;
    q.scene = &plain;
    q.p = points.col(i);
    alignas(16) RTCPointQuery query;
    query.x = q.p.x();
    query.y = q.p.y();
    query.z = q.p.z();
    query.time = 0.0f;
    query.radius = max_radius;
    alignas(16) RTCPointQueryContext context;
    rtcInitPointQueryContext(&context);
    rtcPointQuery(plain.scene, &query, &context, PlainClosestCallback, &q);
    found += q.triangle != RTC_INVALID_GEOMETRY_ID;
    benchmark::DoNotOptimize(q.closest);
    i = (i + 1) % points.cols();
  }
  state.counters["found_share"] = static_cast<double>(found) / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ClosestPlainRtcPointQuery)->Arg(25);

void BM_ClosestBatch(benchmark::State& state) {
  const auto& scene = Scene();
  const Eigen::Matrix3Xd points = NearSurfacePoints(static_cast<int>(state.range(0)));
  std::vector<glide::ClosestPoint> out;
  for (auto _ : state) {
    scene.ClosestBatch(points, out, 0.025);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * points.cols());
}
BENCHMARK(BM_ClosestBatch)->Arg(16384)->UseRealTime();

void BM_SignedDistanceSingle(benchmark::State& state) {
  const auto& scene = Scene();
  const Eigen::Matrix3Xd points = NearSurfacePoints(4096);
  Eigen::Index i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(scene.SignedDistance(points.col(i), 0.025));
    i = (i + 1) % points.cols();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SignedDistanceSingle);

struct Rays {
  Eigen::Matrix3Xd origins, directions;
};

Rays RandomRays(int n) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> spread(-0.12, 0.12);
  Rays rays{Eigen::Matrix3Xd(3, n), Eigen::Matrix3Xd(3, n)};
  for (int i = 0; i < n; ++i) {
    rays.origins.col(i) = Eigen::Vector3d(spread(rng), spread(rng), 0.5);  // most hit, some miss
    rays.directions.col(i) = Eigen::Vector3d(0.1 * spread(rng), 0.1 * spread(rng), -1.0).normalized();
  }
  return rays;
}

void BM_RaySingle(benchmark::State& state) {
  const auto& scene = Scene();
  const Rays rays = RandomRays(4096);
  Eigen::Index i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(scene.Intersect(rays.origins.col(i), rays.directions.col(i)));
    i = (i + 1) % rays.origins.cols();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RaySingle);

void BM_RayBatch16(benchmark::State& state) {
  const auto& scene = Scene();
  const Rays rays = RandomRays(static_cast<int>(state.range(0)));
  std::vector<std::optional<glide::RayHit>> out;
  for (auto _ : state) {
    scene.IntersectBatch(rays.origins, rays.directions, out);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * rays.origins.cols());
}
BENCHMARK(BM_RayBatch16)->Arg(512 * 424)->UseRealTime();

}  // namespace
