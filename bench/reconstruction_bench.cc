// Reconstruction time (CGAL jet smoothing + Advancing Front) against the point count, on a
// noisy dome patch like a depth frame's (2 mm noise along z, jittered grid).

#include <cmath>
#include <random>

#include <benchmark/benchmark.h>

#include "surface/reconstruction.h"

namespace {

glide::SurfaceCloud Dome(int points, unsigned seed) {
  const int side = static_cast<int>(std::lround(std::sqrt(points)));
  const double half = 0.1, step = 2 * half / side, radius = 0.3;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.002);
  std::uniform_real_distribution<double> jitter(-0.3 * step, 0.3 * step);
  glide::SurfaceCloud cloud;
  cloud.points.resize(3, side * side);
  cloud.normals.resize(3, side * side);
  int n = 0;
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j, ++n) {
      const double x = -half + i * step + jitter(rng), y = -half + j * step + jitter(rng);
      const Eigen::Vector3d p(x, y, std::sqrt(radius * radius - x * x - y * y) - radius);
      cloud.points.col(n) = p + Eigen::Vector3d(0, 0, noise(rng));
      cloud.normals.col(n) = (p + Eigen::Vector3d(0, 0, radius)).normalized();
    }
  }
  cloud.width = n;
  return cloud;
}

void BM_Reconstruct(benchmark::State& state) {
  const glide::SurfaceCloud cloud = Dome(static_cast<int>(state.range(0)), 3);
  glide::Reconstruction r;
  for (auto _ : state) {
    r = glide::ReconstructSurface(cloud);
    benchmark::DoNotOptimize(r.mesh.triangles.data());
  }
  state.counters["points"] = static_cast<double>(cloud.size());
  state.counters["faces"] = static_cast<double>(r.mesh.triangles.cols());
  state.counters["jet_k"] = r.smoothing_neighbors;
  state.counters["points_per_s"] = benchmark::Counter(static_cast<double>(cloud.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Reconstruct)->Arg(2000)->Arg(5000)->Arg(10000)->Arg(20000)->Arg(40000)->Unit(benchmark::kMillisecond);

void BM_ReconstructRaw(benchmark::State& state) {  // AFSR alone (no smoothing)
  const glide::SurfaceCloud cloud = Dome(static_cast<int>(state.range(0)), 3);
  glide::ReconstructionOptions options;
  options.smooth = false;
  for (auto _ : state) benchmark::DoNotOptimize(glide::ReconstructSurface(cloud, options).mesh.triangles.data());
}
BENCHMARK(BM_ReconstructRaw)->Arg(5000)->Arg(20000)->Unit(benchmark::kMillisecond);

}  // namespace
