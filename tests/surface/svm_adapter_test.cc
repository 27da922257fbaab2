// The libsvm adapter: argument checks, the floating-point mode a fit holds, and libsvm's
// predictor owned through a movable handle.

#include "surface/svm_adapter.h"

#include <gtest/gtest.h>

#include <utility>

#include "io/error.h"
#include "tests/surface/field_test_shapes.h"

#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

namespace glide::internal {
namespace {

TEST(SvmAdapter, TrainLevelRefusesBadParametersSizesAndTolerance) {
  const Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 10);
  const Eigen::VectorXd y = Eigen::VectorXd::Zero(10);
  EXPECT_THROW(TrainLevel(x, y, {0.0, 1.0, 0.001}, 1e-3, nullptr), InputError);
  EXPECT_THROW(TrainLevel(x, y, {0.1, -1.0, 0.001}, 1e-3, nullptr), InputError);
  EXPECT_THROW(TrainLevel(x, y, {0.1, 1.0, 1.5}, 1e-3, nullptr), InputError);
  EXPECT_THROW(TrainLevel(x, y, {0.1, 1.0, 0.001}, 0.0, nullptr), InputError);
  EXPECT_THROW(TrainLevel(x, Eigen::VectorXd::Zero(9), {0.1, 1.0, 0.001}, 1e-3, nullptr), InputError);
  EXPECT_THROW(TrainLevel(x.leftCols(1), y.head(1), {0.1, 1.0, 0.001}, 1e-3, nullptr), InputError);
}

#if defined(__SSE2__)
TEST(SvmAdapter, TheFloatingPointModeFlushesDenormalsAndRestoresTheCallersMode) {
  const unsigned before = _mm_getcsr();
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_OFF);
  const unsigned callers = _mm_getcsr();
  {
    const FixedFloatingPointMode mode;
    EXPECT_EQ(_MM_GET_FLUSH_ZERO_MODE(), static_cast<unsigned>(_MM_FLUSH_ZERO_ON));
  }
  EXPECT_EQ(_mm_getcsr(), callers);
  _mm_setcsr(before);
}
#endif

TEST(SvmAdapter, AMovedLibsvmModelPredictsAsBefore) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u);
  TrainingOptions options;
  options.max_surface_points = 200;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "wave"), options);
  TrainCost cost;
  const DistanceField field = TrainField(set, {0.1, 0.3, 0.0005}, 1e-3, &cost);
  EXPECT_GT(cost.iterations, 0);
  EXPECT_EQ(cost.work, static_cast<double>(cost.iterations) * static_cast<double>(set.x.cols()));
  LibsvmModel model(field);
  const Eigen::Vector3d x(0.01, -0.02, 0.05);
  const double expected = model.Predict(x);
  EXPECT_NEAR(expected, field.EvaluateReference(x).gamma, 1e-9);
  LibsvmModel moved(std::move(model));
  EXPECT_EQ(moved.Predict(x), expected);
  LibsvmModel assigned(field);
  assigned = std::move(moved);
  EXPECT_EQ(assigned.Predict(x), expected);
}

}  // namespace
}  // namespace glide::internal
