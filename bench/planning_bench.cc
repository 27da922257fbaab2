// Planner speed: one LMDS evaluation on a DistanceField with N support vectors
// (LmdsEval/1000: goal under 1 us), the same with the field's observed space consulted on
// every evaluation (LmdsEvalObserved), the observed-space lookup alone (SpaceLookup: goal
// under 50 ns), a whole planned trajectory, a region's coverage path and program (goal under
// 0.5 s), and the non-penetration gate over a 10,000-sample trajectory on a 100k-triangle mesh (goal
// under 5 ms).

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"
#include "planning/coverage.h"
#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/program.h"
#include "planning/trajectory.h"
#include "surface/distance_field.h"
#include "surface/mesh_scene.h"
#include "surface/observed_space.h"

namespace glide {
namespace {

// A field shaped like a fitted one: N support vectors on and +/-1 cm off the plane
// z = 0.3 over a 20 cm patch, coefficients of the sign of their offset, b chosen so the
// zero level set passes through the target.
DistanceField BenchField(int n, const Eigen::Vector3d& target) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  Eigen::Matrix3Xd sv(3, n);
  Eigen::VectorXd a(n);
  for (int i = 0; i < n; ++i) {
    const int layer = i % 3 - 1;  // -1, 0, +1
    sv.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + 0.01 * layer);
    a(i) = 0.02 * layer + 0.001 * (u(rng) * 10.0);
  }
  TrustedRegion region;
  region.center = Eigen::Vector3d(0.0, 0.0, 0.35);
  region.half_extent = Eigen::Vector3d(0.15, 0.15, 0.15);
  region.min_gradient_norm = 1e-6;
  const DistanceField probe(sv, a, 0.05, 0.0, region);
  return DistanceField(sv, a, 0.05, -probe.Gamma(target), region);
}

// The plane z = 0.3 over the benchmark field's 20 cm patch, sampled every 3 mm, normals +z:
// its observed space (no camera: the shell above it is free).
std::shared_ptr<const ObservedSpace> BenchObservedSpace(const DistanceField& field) {
  SurfaceCloud plane;
  const int side = 67;
  plane.points.resize(3, side * side);
  plane.normals.resize(3, side * side);
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j) {
      plane.points.col(i * side + j) = Eigen::Vector3d(-0.1 + 0.003 * i, -0.1 + 0.003 * j, 0.3);
      plane.normals.col(i * side + j) = Eigen::Vector3d::UnitZ();
    }
  }
  plane.width = side * side;
  return std::make_shared<const ObservedSpace>(BuildObservedSpace(plane, field, ObservedSpaceOptions{}));
}

void EvaluateLmds(benchmark::State& state, bool observed) {
  const Eigen::Vector3d target(0.02, 0.03, 0.3);
  DistanceField field = BenchField(static_cast<int>(state.range(0)), target);
  if (observed) field.SetObservedSpace(BenchObservedSpace(field));
  const Lmds lmds(field, target);
  const Eigen::Vector3d x(-0.03, -0.04, 0.33);
  if (lmds.Evaluate(x).status != LmdsStatus::kOk) {
    state.SkipWithError("the benchmark field is untrusted at the query point");
    return;
  }
  Eigen::Vector3d q = x;
  for (auto _ : state) {
    const LmdsState s = lmds.Evaluate(q);
    benchmark::DoNotOptimize(s.velocity);
    q.x() += 1e-9;  // a different point each call, no caching
  }
  state.counters["support_vectors"] = static_cast<double>(field.size());
}

void LmdsEval(benchmark::State& state) { EvaluateLmds(state, false); }
BENCHMARK(LmdsEval)->Arg(300)->Arg(1000)->Unit(benchmark::kMicrosecond);
void LmdsEvalObserved(benchmark::State& state) { EvaluateLmds(state, true); }
BENCHMARK(LmdsEvalObserved)->Arg(300)->Arg(1000)->Unit(benchmark::kMicrosecond);

// DistanceField::Space over 4,096 points spread through the domain (trusted, free and
// unknown alike), cycled: per query.
void SpaceLookup(benchmark::State& state) {
  const Eigen::Vector3d target(0.02, 0.03, 0.3);
  DistanceField field = BenchField(300, target);
  field.SetObservedSpace(BenchObservedSpace(field));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.12, 0.12), h(0.22, 0.48);
  std::vector<Eigen::Vector3d> points(4096);
  for (auto& p : points) p = Eigen::Vector3d(u(rng), u(rng), h(rng));
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(field.Space(points[i]));
    i = (i + 1) & 4095;
  }
}
BENCHMARK(SpaceLookup)->Unit(benchmark::kNanosecond);

void PlanTrajectory(benchmark::State& state) {
  const Eigen::Vector3d target(0.02, 0.03, 0.3);
  const DistanceField field = BenchField(static_cast<int>(state.range(0)), target);
  const Lmds lmds(field, target);
  int steps = 0;
  for (auto _ : state) {
    const PlannedTrajectory traj = IntegrateTrajectory(lmds, Eigen::Vector3d(-0.05, -0.06, 0.35));
    steps = traj.steps;
    benchmark::DoNotOptimize(traj.final_error_m);
  }
  state.counters["steps"] = steps;
}
BENCHMARK(PlanTrajectory)->Arg(1000)->Unit(benchmark::kMillisecond);

// A region on the same field: the disc of 3 cm around the target sampled on the surface and
// its raster coverage path (PlanRegion), and its whole program (PlanDiscProgram: goal under
// 0.5 s); PlanTrajectory, one stroke, in the same run is their baseline.
RegionSpec BenchDisc() {
  RegionSpec spec;
  spec.radius = 0.03;
  spec.text = "disc:0.03";
  return spec;
}

CoveragePath BenchCoveragePath(const DistanceField& field, const Eigen::Vector3d& target) {
  const CoverageOptions options;
  const SurfaceRegion region = SampleRegion(FieldQueryOf(field), target, BenchDisc(), options);
  return PlanCoveragePath(FieldQueryOf(field), region, options);
}

void PlanRegion(benchmark::State& state) {
  const Eigen::Vector3d target(0.02, 0.03, 0.3);
  const DistanceField field = BenchField(static_cast<int>(state.range(0)), target);
  double length = 0.0;
  for (auto _ : state) {
    length = BenchCoveragePath(field, target).length();
    benchmark::DoNotOptimize(length);
  }
  state.counters["path_m"] = length;
}
BENCHMARK(PlanRegion)->Arg(1000)->Unit(benchmark::kMillisecond);

// That region's whole program: PlanRegion, then the LMDS integrated along the path from 1 cm
// above its first point (the bench field is a distance only near its plane), to the lift.
void PlanDiscProgram(benchmark::State& state) {
  const Eigen::Vector3d target(0.02, 0.03, 0.3);
  const DistanceField field = BenchField(static_cast<int>(state.range(0)), target);
  const ProgramOptions program;
  int steps = 0, reached = 0;
  for (auto _ : state) {
    const CoveragePath path = BenchCoveragePath(field, target);
    Lmds lmds(field, path.points.front(), ProgramLmdsOptions(LmdsOptions{}, program));
    const Eigen::Vector3d start = path.points.front() + Eigen::Vector3d(0.0, 0.0, 0.01);
    const PlannedTrajectory traj = IntegrateProgram(lmds, start, path, program);
    steps = traj.steps;
    reached = traj.reached ? 1 : 0;
    benchmark::DoNotOptimize(traj.final_error_m);
  }
  state.counters["steps"] = steps;
  state.counters["reached"] = reached;
}
BENCHMARK(PlanDiscProgram)->Arg(1000)->Unit(benchmark::kMillisecond);


// 225 x 225 vertices: 100,352 triangles of a wavy sheet over 30 cm; the trajectory slides
// on it 0.1-0.3 mm above, 0.2 mm between samples (0.2 m/s at 1 ms), the first 2,000
// samples approaching from 5 cm.
void Gate(benchmark::State& state) {
  const auto height = [](double x, double y) { return 0.3 + 0.01 * std::sin(20.0 * x) * std::cos(15.0 * y); };
  const int nv = 225;
  TriangleMesh mesh;
  mesh.vertices.resize(3, nv * nv);
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nv; ++i) {
      const double x = -0.15 + 0.3 * i / (nv - 1), y = -0.15 + 0.3 * j / (nv - 1);
      mesh.vertices.col(j * nv + i) = Eigen::Vector3d(x, y, height(x, y));
    }
  }
  mesh.triangles.resize(3, 2 * (nv - 1) * (nv - 1));
  int t = 0;
  for (int j = 0; j + 1 < nv; ++j) {
    for (int i = 0; i + 1 < nv; ++i) {
      const int v = j * nv + i;
      mesh.triangles.col(t++) = Eigen::Vector3i(v, v + 1, v + nv + 1);
      mesh.triangles.col(t++) = Eigen::Vector3i(v, v + nv + 1, v + nv);
    }
  }
  const MeshScene scene(mesh);
  const int n = static_cast<int>(state.range(0));
  std::vector<TrajectorySample> samples(static_cast<std::size_t>(n));
  const int approach = n / 5;
  double angle = 0.0;
  for (int k = 0; k < n; ++k) {
    // An Archimedean spiral around the patch centre, 0.2 mm per sample, radius 1-11 cm.
    const double radius = 0.01 + 0.0015 * angle;
    angle += 2e-4 / radius;
    const double x = radius * std::cos(angle), y = radius * std::sin(angle);
    const double lift = k < approach ? 0.05 * (1.0 - static_cast<double>(k) / approach) : 0.0;
    samples[static_cast<std::size_t>(k)].t = 1e-3 * k;
    samples[static_cast<std::size_t>(k)].x =
        Eigen::Vector3d(x, y, height(x, y) + 2e-4 + 1e-4 * std::sin(0.01 * k) + lift);
  }
  GateReport report;
  for (auto _ : state) {
    report = CheckPenetration(scene, samples);
    benchmark::DoNotOptimize(report.min_clearance_m);
  }
  if (!report.penetration_free) state.SkipWithError("the benchmark trajectory should pass the gate");
  state.counters["triangles"] = static_cast<double>(mesh.triangles.cols());
  state.counters["closest_queries"] = report.closest_queries;
  state.counters["rays"] = report.rays;
  state.counters["min_clearance_mm"] = report.min_clearance_m * 1e3;
}
BENCHMARK(Gate)->Arg(10000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace glide
