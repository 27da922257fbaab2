// The fit is deterministic: its budget counts libsvm's solver work (iterations x samples),
// not the clock, so the same input, options and seed give a bit-identical model however
// loaded the machine is; a smaller budget tries fewer candidates, the same ones each run.

#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <libsvm/svm.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "io/floating_point.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"
#include "surface/svm_adapter_internal.h"
#include "surface/svr_fit.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

// The model file without its (wall-clock, informational) times.
nlohmann::json WithoutTimes(nlohmann::json doc) {
  doc["fit"].erase("fit_time_s");
  doc["fit"].erase("total_time_s");
  for (auto& c : doc["fit"]["candidates"]) c.erase("fit_time_s");
  for (auto& f : doc["fit"]["split"]["fits"]) f.erase("total_time_s");  // every fit the split made
  doc.erase("provenance");  // version, commit and host: not the model
  return doc;
}

void ExpectIdentical(const FieldFit& a, const FieldFit& b) {
  ASSERT_EQ(a.field.size(), b.field.size());
  ASSERT_EQ(a.field.level_count(), b.field.level_count());
  for (std::size_t l = 0; l < a.field.level_count(); ++l) {
    const FieldLevel& la = a.field.levels()[l];
    const FieldLevel& lb = b.field.levels()[l];
    ASSERT_EQ(la.coefficients.size(), lb.coefficients.size()) << "level " << l;
    EXPECT_TRUE((la.support_vectors.array() == lb.support_vectors.array()).all()) << "level " << l;
    EXPECT_TRUE((la.coefficients.array() == lb.coefficients.array()).all()) << "level " << l;
    EXPECT_EQ(la.sigma, lb.sigma) << "level " << l;
    EXPECT_EQ(la.b, lb.b) << "level " << l;
  }
  EXPECT_EQ(a.field.b(), b.field.b());
  EXPECT_EQ(a.stats.candidates.size(), b.stats.candidates.size());
  EXPECT_EQ(a.stats.final_iterations, b.stats.final_iterations);
  EXPECT_EQ(WithoutTimes(FieldModelJson(a)).dump(), WithoutTimes(FieldModelJson(b)).dump());
}

TEST(FieldFitDeterminism, SameInputTwiceGivesABitIdenticalModel) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.006, 0.0015, 21u);
  FitOptions options;  // auto
  options.max_points = 300;
  const FieldFit first = FitDistanceField(cloud, options, "wave");
  const FieldFit second = FitDistanceField(cloud, options, "wave");
  ASSERT_GT(first.stats.candidates.size(), 3u);
  EXPECT_GT(first.stats.final_iterations, 0);
  EXPECT_GT(first.stats.final_work, 0.0);
  EXPECT_LE(first.stats.search_work + first.stats.final_work,
            1.5 * first.stats.work_budget);  // the budget holds (its prediction is conservative)
  ExpectIdentical(first, second);
}

TEST(FieldFitDeterminism, ASmallBudgetStopsTheSearchAtTheSamePointEveryRun) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.006, 0.0015, 21u);
  FitOptions options;
  options.max_points = 300;
  const FieldFit full = FitDistanceField(cloud, options, "wave");
  options.time_budget_s = 0.05;  // nominal seconds: a work budget of 0.05 x kReferenceWorkPerSecond
  const FieldFit first = FitDistanceField(cloud, options, "wave");
  const FieldFit second = FitDistanceField(cloud, options, "wave");
  EXPECT_LT(first.stats.candidates.size(), full.stats.candidates.size());
  EXPECT_GE(first.stats.candidates.size(), 1u);
  ExpectIdentical(first, second);
}

// Embree callers switch flush-to-zero on for their thread; the kernel of far-apart samples
// underflows into denormals, so a fit must not depend on the caller's mode.
TEST(FieldFitDeterminism, TheCallersFlushToZeroModeDoesNotChangeTheModel) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.006, 0.0015, 21u);
  FitOptions options;
  options.max_points = 300;
  FieldFit plain, flushed;
  std::thread([&] { plain = FitDistanceField(cloud, options, "wave"); }).join();  // a new thread: IEEE default
  std::thread([&] {
    const ScopedFlushToZero flush_to_zero;
    flushed = FitDistanceField(cloud, options, "wave");
  }).join();
  ExpectIdentical(plain, flushed);
}

TEST(FieldFitDeterminism, TrainFieldReportsTheSolverWork) {
  const SurfaceCloud cloud = test::SampleShape(test::PlaneShape(), 0.01, 0.001, 5u);
  TrainingOptions o;
  o.max_surface_points = 300;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "plane"), o);
  TrainCost cost;
  (void)TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &cost);
  EXPECT_GT(cost.iterations, 10);
  EXPECT_DOUBLE_EQ(cost.work, static_cast<double>(cost.iterations) * static_cast<double>(set.x.cols()));
}

// libsvm keeps one print function, globally. Someone else's installed since glide's first
// fit makes a fit that is asked for its work fail (not count zero, which would void the
// budget); RouteLibsvmOutput puts glide's back.
TEST(FieldFitDeterminism, AnotherLibsvmPrintFunctionFailsTheFitUntilGlidesIsRestored) {
  const SurfaceCloud cloud = test::SampleShape(test::PlaneShape(), 0.01, 0.001, 5u);
  TrainingOptions o;
  o.max_surface_points = 300;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "plane"), o);
  TrainCost cost;
  (void)TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &cost);  // glide's print function installed
  svm_set_print_string_function([](const char*) {});
  EXPECT_THROW((void)TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &cost), Error);
  internal::RouteLibsvmOutput();
  TrainCost restored;
  (void)TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &restored);
  EXPECT_EQ(restored.iterations, cost.iterations);
}

// Fits on two threads at once (a library caller may run items side by side on threads)
// each count their own solver's iterations, so each gives the model of the fit run alone.
TEST(FieldFitDeterminism, TwoFitsAtOnceEachGiveTheModelOfTheFitAlone) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.006, 0.0015, 21u);
  FitOptions options;
  options.max_points = 300;
  options.time_budget_s = 0.05;
  const FieldFit alone = FitDistanceField(cloud, options, "wave");
  FieldFit first, second;
  std::thread a([&] { first = FitDistanceField(cloud, options, "wave"); });
  std::thread b([&] { second = FitDistanceField(cloud, options, "wave"); });
  a.join();
  b.join();
  ExpectIdentical(alone, first);
  ExpectIdentical(alone, second);
}

}  // namespace
}  // namespace glide
