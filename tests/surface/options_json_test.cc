// The reconstruction's and the field metrics' options are recorded whole (the provenance of
// glide run's files): every field is in ToJson under its own name with its value.

#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "surface/field_metrics.h"
#include "surface/reconstruction.h"
#include "tests/support/json_leaves.h"

namespace glide {
namespace {

using nlohmann::json;

// Each test names the struct's fields in a structured binding, which stops compiling when a
// field is added, until it is given a value here and its key is checked.

TEST(ReconstructionOptionsJson, RecordsEveryFieldWithItsValue) {
  ReconstructionOptions o;
  auto& [smoothing_neighbors, smooth, max_smoothing_radius_m, target_residual_noise_m, spacing_neighbors,
         max_perimeter_spacings, radius_ratio_bound, beta] = o;
  std::tie(smoothing_neighbors, smooth, max_smoothing_radius_m, target_residual_noise_m, spacing_neighbors,
           max_perimeter_spacings, radius_ratio_bound, beta) =
      std::make_tuple(33, false, 0.013, 0.00041, 7, 11.0, 4.5, 0.53);
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"smoothing_neighbors", 33}, {"smooth", false}, {"max_smoothing_radius_m", 0.013},
                     {"target_residual_noise_m", 0.00041}, {"spacing_neighbors", 7}, {"max_perimeter_spacings", 11.0},
                     {"radius_ratio_bound", 4.5}, {"beta_rad", 0.53}}));
  EXPECT_EQ(test::CountLeaves(j), 8u);
  EXPECT_TRUE(ReconstructionOptions{}.ToJson().at("smoothing_neighbors").is_null());
}

TEST(FieldMetricsOptionsJson, RecordsEveryFieldWithItsValue) {
  FieldMetricsOptions o;
  auto& [part, band_m, surface_samples, coverage_tolerance_m, grid_step_m, visibility_tolerance_m, smooth_radius_m,
         smooth_max_deg, seed] = o;
  std::tie(part, band_m, surface_samples, coverage_tolerance_m, grid_step_m, visibility_tolerance_m, smooth_radius_m,
           smooth_max_deg, seed) = std::make_tuple(MeasuredPart::kUnseen, 0.0051, 19999, 0.0011, 0.0007, 0.0021,
                                                   0.0041, 14.0, 5);
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"part", "unseen"}, {"band_m", 0.0051}, {"surface_samples", 19999},
                     {"coverage_tolerance_m", 0.0011}, {"grid_step_m", 0.0007}, {"visibility_tolerance_m", 0.0021},
                     {"smooth_radius_m", 0.0041}, {"smooth_max_deg", 14.0}, {"seed", 5}}));
  EXPECT_EQ(test::CountLeaves(j), 9u);
}

}  // namespace
}  // namespace glide
