// The planner's, the integration's, the gate's and the run points' options are recorded
// whole: every field of each struct is in its JSON under its own name with its value.

#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "planning/plan_summary.h"
#include "planning/run_points.h"
#include "tests/support/json_leaves.h"

namespace glide {
namespace {

using nlohmann::json;

// Each test names the struct's fields in a structured binding, which stops compiling when a
// field is added, until it is given a value here and its key is checked.

TEST(LmdsOptionsJson, RecordsEveryFieldWithItsValue) {
  LmdsOptions o;
  auto& [kappa, v, taper_radius, tool_radius, contact_gain, contact_band, singular_radius, max_target_offset,
         landing_speed, landing_band, landing_rate, feed, projection_iterations, projection_tolerance] = o;
  std::tie(kappa, v, taper_radius, tool_radius, contact_gain, contact_band, singular_radius, max_target_offset,
           landing_speed, landing_band, landing_rate, feed, projection_iterations, projection_tolerance) =
      std::make_tuple(0.21, 19.0, 0.011, 0.0051, 9.5, 0.0021, 0.0011, 0.012, 0.0071, 0.0013, 31.0, 0.022, 29, 2e-5);
  const json j = ToJson(o);
  EXPECT_EQ(j, (json{{"kappa_m_per_s", 0.21}, {"v_per_m", 19.0}, {"taper_radius_m", 0.011}, {"tool_radius_m", 0.0051},
                     {"contact_gain_per_s", 9.5}, {"contact_band_m", 0.0021}, {"singular_radius_m", 0.0011},
                     {"max_target_offset_m", 0.012}, {"landing_speed_m_per_s", 0.0071}, {"landing_band_m", 0.0013},
                     {"landing_rate_per_s", 31.0}, {"feed_m_per_s", 0.022}, {"projection_iterations", 29},
                     {"projection_tolerance_m", 2e-5}}));
  EXPECT_EQ(test::CountLeaves(j), 14u);
}

TEST(IntegrationOptionsJson, RecordsEveryFieldWithItsValue) {
  IntegrationOptions o;
  auto& [time_step, max_steps, convergence_tolerance, max_start_penetration, contact_distance, integrator] = o;
  std::tie(time_step, max_steps, convergence_tolerance, max_start_penetration, contact_distance, integrator) =
      std::make_tuple(2e-3, 12345, 2e-4, 6e-4, 1.5e-3, Integrator::kEuler);
  const json j = ToJson(o);
  EXPECT_EQ(j, (json{{"time_step_s", 2e-3}, {"max_steps", 12345}, {"convergence_tolerance_m", 2e-4},
                     {"max_start_penetration_m", 6e-4}, {"contact_distance_m", 1.5e-3}, {"integrator", "euler"}}));
  EXPECT_EQ(test::CountLeaves(j), 6u);
}

TEST(GateOptionsJson, RecordsEveryFieldWithItsValue) {
  GateOptions o;
  auto& [tolerance, search_radius, tool_radius, through_cosine] = o;
  std::tie(tolerance, search_radius, tool_radius, through_cosine) = std::make_tuple(1.5e-3, 0.004, 0.0052, -0.4);
  const json j = ToJson(o);
  EXPECT_EQ(j, (json{{"tolerance_m", 1.5e-3}, {"search_radius_m", 0.004}, {"tool_radius_m", 0.0052},
                     {"through_cosine", -0.4}}));
  EXPECT_EQ(test::CountLeaves(j), 4u);
}

TEST(RunPointsOptionsJson, RecordsEveryFieldWithItsValue) {
  RunPointsOptions o;
  auto& [face_angle_deg, min_inset_m, height_m, max_lateral_m, tool_radius_m] = o;
  std::tie(face_angle_deg, min_inset_m, height_m, max_lateral_m, tool_radius_m) =
      std::make_tuple(36.0, 0.011, 0.056, 0.13, 0.0053);
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"face_angle_deg", 36.0}, {"min_inset_m", 0.011}, {"height_m", 0.056}, {"max_lateral_m", 0.13},
                     {"tool_radius_m", 0.0053}}));
  EXPECT_EQ(test::CountLeaves(j), 5u);
}

}  // namespace
}  // namespace glide
