// Distance-field speed: Gamma + grad Gamma per query for glide's DistanceField, libsvm's
// svm_predict (value only) and a plain Eigen loop (double, one support vector at a time),
// registered as FieldEval/<impl>/<support vectors> so they compare line by line; and the
// libsvm fit time against the number of training samples.

#include <random>
#include <utility>
#include <vector>

#include <benchmark/benchmark.h>

#include "io/heap.h"
#include "surface/distance_field.h"
#include "surface/svr_fit.h"
#include "surface/training_set.h"
#include "tests/surface/field_test_shapes.h"

namespace {

glide::DistanceField MakeField(int n) {
  std::mt19937 rng(static_cast<unsigned>(n));
  std::uniform_real_distribution<double> u(-0.15, 0.15), a(-0.5, 0.5);
  Eigen::Matrix3Xd sv(3, n);
  Eigen::VectorXd coef(n);
  for (int i = 0; i < n; ++i) {
    sv.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + 0.2 * u(rng));
    coef[i] = a(rng);
  }
  glide::TrustedRegion region;
  region.center = Eigen::Vector3d(0, 0, 0.3);
  region.half_extent = Eigen::Vector3d(0.2, 0.2, 0.2);
  return glide::DistanceField(sv, coef, 0.08, 0.0, region);
}

// N support vectors over two levels as auto's fits have them: 7/8 coarse (sigma 8 cm), 1/8
// fine (1 cm) near the queries.
glide::DistanceField MakeTwoLevelField(int n) {
  const glide::DistanceField coarse = MakeField(n - n / 8);
  std::mt19937 rng(static_cast<unsigned>(n) + 1u);
  std::uniform_real_distribution<double> u(-0.15, 0.15), a(-0.005, 0.005);
  glide::FieldLevel fine;
  fine.support_vectors.resize(3, n / 8);
  fine.coefficients.resize(n / 8);
  for (int i = 0; i < n / 8; ++i) {
    fine.support_vectors.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + 0.2 * u(rng));
    fine.coefficients[i] = a(rng);
  }
  fine.sigma = 0.01;
  std::vector<glide::FieldLevel> levels = coarse.levels();
  levels.push_back(std::move(fine));
  return glide::DistanceField(std::move(levels), coarse.trusted_region());
}

// N support vectors over two pieces as auto's split fits have them: 7/8 in the face piece,
// 1/8 in a gated side piece whose gate holds half of the queries (x > 0), so the cost of the
// gate test and of evaluating the second piece where it applies shows.
glide::DistanceField MakeTwoPieceField(int n) {
  const glide::DistanceField face = MakeField(n - n / 8);
  const glide::DistanceField side = MakeField(n / 8);
  glide::FieldPiece piece;
  piece.levels = side.levels();
  piece.gate.center = Eigen::Vector3d(0.1, 0.0, 0.3);
  piece.gate.half_extent = Eigen::Vector3d(0.1, 0.2, 0.2);
  return glide::DistanceField(face.levels(), face.trusted_region(), {piece});
}

Eigen::Matrix3Xd Queries() {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  Eigen::Matrix3Xd q(3, 64);
  for (int i = 0; i < 64; ++i) q.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + u(rng));
  return q;
}

void SetCounters(benchmark::State& state, int n) {
  state.counters["ns_per_sv"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * n * 1e-9, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// Single-point Evaluate over 64 queries in turn.
void EvaluateLoop(benchmark::State& state, const glide::DistanceField& field, int n) {
  const Eigen::Matrix3Xd q = Queries();
  Eigen::Index k = 0;
  for (auto _ : state) {
    const glide::FieldSample s = field.Evaluate(q.col(k));
    benchmark::DoNotOptimize(s);
    k = (k + 1) & 63;
  }
  SetCounters(state, n);
}

void Glide(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  EvaluateLoop(state, MakeField(n), n);
}

// The same N split over two levels: the per-level loop's overhead.
void GlideTwoLevels(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  EvaluateLoop(state, MakeTwoLevelField(n), n);
}

// The same N split over two pieces (a face and a gated side).
void GlideTwoPieces(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  EvaluateLoop(state, MakeTwoPieceField(n), n);
}

void Libsvm(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const glide::DistanceField field = MakeField(n);
  const glide::internal::LibsvmModel model(field);
  const Eigen::Matrix3Xd q = Queries();
  Eigen::Index k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(model.Predict(q.col(k)));
    k = (k + 1) & 63;
  }
  SetCounters(state, n);
}

// The plain loop LASA-style code uses: Eigen, double, one support vector at a time.
void EigenLoop(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const glide::DistanceField field = MakeField(n);
  const Eigen::Matrix3Xd& sv = field.levels().front().support_vectors;
  const Eigen::VectorXd& a = field.levels().front().coefficients;
  const double lambda = 1.0 / (2.0 * field.levels().front().sigma * field.levels().front().sigma);
  const Eigen::Matrix3Xd q = Queries();
  Eigen::Index k = 0;
  for (auto _ : state) {
    const Eigen::Vector3d x = q.col(k);
    double gamma = field.b();
    Eigen::Vector3d grad = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d d = x - sv.col(i);
      const double w = a[i] * std::exp(-lambda * d.squaredNorm());
      gamma += w;
      grad += (-2.0 * lambda * w) * d;
    }
    benchmark::DoNotOptimize(gamma);
    benchmark::DoNotOptimize(grad);
    k = (k + 1) & 63;
  }
  SetCounters(state, n);
}

// One libsvm fit against the number of surface points (250 to 6,000 of a noisy sphere cap of
// 11,300 points, 2 mm apart; training samples = surface points x (1 + 2 offsets) + shell),
// auto-like parameters (docs/method.md section 1): sigma 0.1 m, C 0.3, epsilon 0.5 mm.
// Counters: libsvm's iterations and the work (iterations x samples) the deterministic budget
// counts; work / time is the machine's rate (kReferenceWorkPerSecond). Time grows as samples^2
// and faster once libsvm's 200 MB kernel cache no longer holds the samples^2 x 4 bytes matrix
// (about 7,000 samples).
void Fit(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  const glide::SurfaceCloud cloud =
      glide::ValidatedSurface(glide::test::SampleShape(glide::test::SphereCapShape(), 0.002, 0.0015, 1u), "cap");
  glide::TrainingOptions options;
  options.max_surface_points = static_cast<int>(state.range(0));
  const glide::TrainingSet set = glide::BuildTrainingSet(cloud, options);
  Eigen::Index sv = 0;
  glide::TrainCost cost;
  for (auto _ : state) {
    const glide::DistanceField field = glide::TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &cost);
    sv = field.size();
  }
  state.counters["samples"] = static_cast<double>(set.x.cols());
  state.counters["support_vectors"] = static_cast<double>(sv);
  state.counters["iterations"] = static_cast<double>(cost.iterations);
  state.counters["work"] = cost.work;
}

// The whole --preset auto fit (search + final + fine level) at the default budget, on the analytic wave.
void FitAuto(benchmark::State& state) {
  glide::KeepFreedMemory();  // as glide does
  const glide::SurfaceCloud cloud = glide::test::SampleShape(glide::test::WaveShape(), 0.004, 0.0015, 9u);
  glide::FitOptions options;
  options.max_points = static_cast<int>(state.range(0));
  glide::FieldFit fit;
  for (auto _ : state) fit = glide::FitDistanceField(cloud, options, "wave");
  state.counters["candidates"] = static_cast<double>(fit.stats.candidates.size());
  state.counters["support_vectors"] = static_cast<double>(fit.field.size());
  state.counters["levels"] = static_cast<double>(fit.field.level_count());
  state.counters["work"] = fit.stats.search_work + fit.stats.final_work + fit.stats.fine_work;
  state.counters["work_budget"] = fit.stats.work_budget;
}

}  // namespace

BENCHMARK(Glide)->Name("FieldEval/glide")->Arg(100)->Arg(300)->Arg(1000)->Arg(3000);
BENCHMARK(GlideTwoLevels)->Name("FieldEval/glide_two_levels")->Arg(100)->Arg(300)->Arg(1000)->Arg(3000);
BENCHMARK(GlideTwoPieces)->Name("FieldEval/glide_two_pieces")->Arg(100)->Arg(300)->Arg(1000)->Arg(3000);
BENCHMARK(Libsvm)->Name("FieldEval/libsvm")->Arg(100)->Arg(300)->Arg(1000)->Arg(3000);
BENCHMARK(EigenLoop)->Name("FieldEval/eigen")->Arg(100)->Arg(300)->Arg(1000)->Arg(3000);
BENCHMARK(Fit)
    ->Name("FieldFit/surface_points")
    ->Arg(250)
    ->Arg(500)
    ->Arg(1000)
    ->Arg(1500)
    ->Arg(3000)
    ->Arg(6000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
// Wall time: the search's candidates run on every core.
BENCHMARK(FitAuto)->Name("FieldFit/auto")->Arg(800)->Arg(1500)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
