// Library paths that a library caller may run side by side, run side by side in one
// process so that ThreadSanitizer sees them: two distance-field fits at once (libsvm, its
// print function, glide's work budget), and two threads querying one MeshScene at once
// (Embree, TBB). Exit status 0 when every concurrent result equals the same computation run
// alone; 1 otherwise; TSan itself exits with TSAN_OPTIONS' exitcode on a report. With
// --race, a deliberate race instead, for the test that the harness catches one. With
// --batch DATASET OUT, `glide process`'s work on threads of this process
// (BatchIsolation::kThreads, two at once: the item log routing, the progress, every stage of
// an item) instead of the CLI's worker processes; exit status 1 if an item failed.

#include <fmt/format.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "apps/pipeline/process.h"
#include "io/geometry.h"
#include "surface/mesh_scene.h"
#include "surface/svr_fit.h"

namespace glide {
namespace {

// A 0.2 m square patch of z = 0.01 sin(2 pi x / 0.1) m, n x n points with outward (upward)
// normals: curved enough for the auto search to try several candidates.
SurfaceCloud WavePatch(int n) {
  SurfaceCloud cloud;
  cloud.points.resize(3, n * n);
  cloud.normals.resize(3, n * n);
  constexpr double kPi = 3.14159265358979323846;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = 0.2 * i / (n - 1), y = 0.2 * j / (n - 1);
      const double slope = 0.01 * 2.0 * kPi / 0.1 * std::cos(2.0 * kPi * x / 0.1);
      cloud.points.col(i * n + j) << x, y, 0.01 * std::sin(2.0 * kPi * x / 0.1);
      cloud.normals.col(i * n + j) = Eigen::Vector3d(-slope, 0.0, 1.0).normalized();
    }
  }
  cloud.reliable.assign(static_cast<std::size_t>(n * n), 1);
  cloud.width = n * n;
  return cloud;
}

FieldFit SmallFit(const SurfaceCloud& cloud) {
  FitOptions options;
  options.max_points = 200;
  options.time_budget_s = 0.05;  // nominal seconds: a deterministic work budget
  return FitDistanceField(cloud, options, "wave patch");
}

// The field values at a few points off the patch: equal fields give equal values.
Eigen::VectorXd Probe(const FieldFit& fit) {
  Eigen::VectorXd values(5);
  for (int k = 0; k < 5; ++k) values[k] = fit.field.Evaluate(Eigen::Vector3d(0.04 * k, 0.1, 0.01 * (k - 2))).gamma;
  return values;
}

bool SameFit(const FieldFit& a, const FieldFit& b) {
  return a.stats.final_iterations == b.stats.final_iterations && a.stats.search_work == b.stats.search_work &&
         a.field.size() == b.field.size() && Probe(a) == Probe(b);
}

// Two fits at once must each see their own solver's iteration count (the work budget
// depends on it), so both equal the fit run alone.
bool ConcurrentFitsMatchTheFitAlone() {
  const SurfaceCloud cloud = WavePatch(24);
  const FieldFit alone = SmallFit(cloud);
  FieldFit first, second;
  std::thread a([&] { first = SmallFit(cloud); });
  std::thread b([&] { second = SmallFit(cloud); });
  a.join();
  b.join();
  const bool ok = alone.stats.final_iterations > 0 && SameFit(alone, first) && SameFit(alone, second);
  std::printf("concurrent fits: %lld / %lld / %lld final iterations, search work %.6g / %.6g / %.6g: %s\n",
              alone.stats.final_iterations, first.stats.final_iterations, second.stats.final_iterations,
              alone.stats.search_work, first.stats.search_work, second.stats.search_work, ok ? "equal" : "DIFFER");
  return ok;
}

// Two threads query one scene at once (each batch also split over TBB's workers).
bool ConcurrentMeshQueriesMatchTheQueryAlone() {
  TriangleMesh mesh;  // the unit square at z = 0, two triangles, normal +z
  mesh.vertices.resize(3, 4);
  mesh.vertices << 0, 1, 1, 0, 0, 0, 1, 1, 0, 0, 0, 0;
  mesh.triangles.resize(3, 2);
  mesh.triangles << 0, 0, 1, 2, 2, 3;
  const MeshScene scene(mesh, "unit square");
  Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Random(3, 4000);
  const Eigen::VectorXd alone = scene.SignedDistanceBatch(points);
  Eigen::VectorXd first, second;
  std::thread a([&] { first = scene.SignedDistanceBatch(points); });
  std::thread b([&] { second = scene.SignedDistanceBatch(points); });
  a.join();
  b.join();
  const bool ok = first == alone && second == alone;
  std::printf("concurrent mesh queries: %lld points twice at once: %s\n", static_cast<long long>(points.cols()),
              ok ? "equal" : "DIFFER");
  return ok;
}

// Two threads increment one plain int: a data race TSan must report (tsan_test.sh canary).
int DeliberateRace() {
  int counter = 0;
  std::thread a([&] { for (int i = 0; i < 1000; ++i) ++counter; });
  std::thread b([&] { for (int i = 0; i < 1000; ++i) ++counter; });
  a.join();
  b.join();
  std::printf("deliberate race: counter %d\n", counter);
  return 0;
}

// `glide process DATASET --out OUT -j 2 --time-budget 0.2` with its items on threads.
int BatchOnThreads(const std::string& dataset, const std::string& out) {
  ProcessOptions options;
  options.fit.time_budget_s = 0.2;
  options.batch.isolation = BatchIsolation::kThreads;
  options.batch.jobs = 2;
  options.batch.progress = false;
  const BatchResult result = ProcessDataset(dataset, out, options);
  std::printf("batch on threads: %zu items, %d failed\n", result.items.size(), result.failed);
  for (const auto& item : result.items) {
    if (!item.ok) std::printf("  %s: %s\n", item.name.c_str(), item.error.c_str());
  }
  return result.failed == 0 && !result.items.empty() ? 0 : 1;
}

}  // namespace
}  // namespace glide

int main(int argc, char** argv) {
  if (argc == 2 && std::string(argv[1]) == "--race") return glide::DeliberateRace();
  try {
    if (argc == 4 && std::string(argv[1]) == "--batch") return glide::BatchOnThreads(argv[2], argv[3]);
    const bool fits = glide::ConcurrentFitsMatchTheFitAlone();
    const bool queries = glide::ConcurrentMeshQueriesMatchTheQueryAlone();
    return fits && queries ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "concurrent library check: %s\n", e.what());
    return 1;
  }
}
