// MeshScene throughput on a ~100k-triangle UV sphere (r = 0.1 m): closest-point queries
// (single, with and without a start radius, and batched) and rays (single and 16-wide batch).
// items_per_second is queries or rays per second.

#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>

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
