// Held-out validation: the probes it counts and the score's closed form.

#include "surface/field_validation.h"

#include <gtest/gtest.h>

#include "surface/svm_adapter.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

TEST(FieldValidation, TheScoreIsTheSumOfBothErrorsSquaredInTargetUnits) {
  ValidationError v;
  v.rms_m = 0.002;        // 2 target units
  v.normal_rms_deg = 15;  // 3 target units
  EXPECT_DOUBLE_EQ(ValidationScore(v), 4.0 + 9.0);
  EXPECT_EQ(ValidationScore(ValidationError{}), 0.0);
}

TEST(FieldValidation, FiveProbesAPointOrThreeOutsideAndTheirErrorsBounded) {
  const SurfaceCloud cloud = test::SampleShape(test::PlaneShape(), 0.012, 0.0005, 5u);
  TrainingOptions options;
  options.max_surface_points = 200;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "plane"), options);
  ASSERT_GT(set.validation_points.cols(), 0);
  ASSERT_EQ(set.validation_indices.size(), static_cast<std::size_t>(set.validation_points.cols()));
  const DistanceField field = TrainField(set, {0.1, 0.3, 0.0005});
  const ValidationError all = Validate(field, set);
  const ValidationError outside = internal::ValidateOutside(field, set);
  EXPECT_EQ(all.probes, 5 * set.validation_points.cols());
  EXPECT_EQ(outside.probes, 3 * set.validation_points.cols());
  for (const ValidationError& v : {all, outside}) {
    EXPECT_LE(v.rms_m, v.max_abs_m);
    EXPECT_LT(v.rms_m, 0.002);  // a plane, fitted with a wide kernel
    EXPECT_LE(v.normal_p95_deg, 90.0);
    EXPECT_GE(v.trusted_fraction, 0.0);
    EXPECT_LE(v.trusted_fraction, 1.0);
  }
  TrainingSet none = set;
  none.validation_points.resize(3, 0);
  none.validation_normals.resize(3, 0);
  const ValidationError empty = Validate(field, none);
  EXPECT_EQ(empty.probes, 0);
  EXPECT_EQ(empty.rms_m, 0.0);
}

TEST(FieldValidation, HeldOutIndicesNameTheSurfacePointsHeldOut) {
  const SurfaceCloud surface = ValidatedSurface(test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u), "wave");
  TrainingOptions options;
  options.max_surface_points = 300;
  const TrainingSet set = BuildTrainingSet(surface, options);
  for (std::size_t j = 0; j < set.validation_indices.size(); ++j) {
    const auto col = static_cast<Eigen::Index>(j);
    EXPECT_EQ(set.validation_points.col(col), surface.points.col(set.validation_indices[j]));
    EXPECT_EQ(set.validation_normals.col(col), surface.normals.col(set.validation_indices[j]));
  }
}

}  // namespace
}  // namespace glide
