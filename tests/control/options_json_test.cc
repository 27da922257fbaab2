// The controller's and the simulation's options are recorded whole: every field of each
// struct is in its ToJson under its own name with its value.

#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "control/options_json.h"
#include "tests/support/json_leaves.h"

namespace glide::control {
namespace {

using nlohmann::json;

Vector6d Six(double first) { return (Vector6d() << first, 2, 3, 4, 5, 6).finished(); }

json SixJson(double first) { return json::array({first, 2.0, 3.0, 4.0, 5.0, 6.0}); }

// Every field, each with a value none of the others has. The structured bindings name every
// field: one added stops this compiling until it is set here and its key checked below.
ControllerOptions DistinctiveController() {
  ControllerOptions o;
  auto& [kind, period, gains, force_axes, plant, enforce_stability_bound, protection, contact] = o;
  std::tie(kind, period, force_axes, enforce_stability_bound) =
      std::make_tuple(ControllerKind::kVelocityAdaptive, 0.0021, std::array<bool, 6>{true, false, true, false, false, true},
                      false);
  auto& [m, b, k, ki] = gains;
  std::tie(m, b, k, ki) = std::make_tuple(Six(8.1), Six(321.0), Six(51.0), Six(5.1));
  auto& [environment_stiffness, robot_lag, robot_delay_cycles, stiffness_min, stiffness_max] = plant;
  std::tie(environment_stiffness, robot_lag, robot_delay_cycles, stiffness_min, stiffness_max) =
      std::make_tuple(5001.0, 0.0031, 3, 1001.0, 50001.0);
  auto& [p_enabled, contact_threshold, soft_force_limit, hard_force_limit, integral_limit, integral_zone, max_velocity,
         approach_speed, max_reading_age, force_band, max_out_of_band_time, retract_speed, retract_distance] = protection;
  std::tie(p_enabled, contact_threshold, soft_force_limit, hard_force_limit, integral_limit, integral_zone, max_velocity,
           approach_speed, max_reading_age, force_band, max_out_of_band_time, retract_speed, retract_distance) =
      std::make_tuple(false, 1.1, 20.1, 30.1, 19.9, 3.1, Six(0.051), 0.0101, 0.0251, 5.1, 0.51, 0.052, 0.021);
  auto& [c_enabled, tare_time, confirm_ticks, damping_ratio, prior_spread, tracking_budget, unresolved_slope] = contact;
  std::tie(c_enabled, tare_time, confirm_ticks, damping_ratio, prior_spread, tracking_budget, unresolved_slope) =
      std::make_tuple(false, 0.11, 4, 0.81, 3.1e-5, 1.1, 0.21);
  return o;
}

TEST(ControllerOptionsJson, RecordsEveryFieldWithItsValue) {
  const json j = ToJson(DistinctiveController());
  json expected = {{"kind", "vel-adaptive"}, {"period_s", 0.0021}, {"enforce_stability_bound", false},
                   {"force_axes", json::array({true, false, true, false, false, true})}};
  expected["gains"] = {{"m", SixJson(8.1)}, {"b", SixJson(321.0)}, {"k", SixJson(51.0)}, {"ki", SixJson(5.1)}};
  expected["plant"] = {{"environment_stiffness_N_per_m", 5001.0}, {"robot_lag_s", 0.0031}, {"robot_delay_cycles", 3},
                       {"stiffness_min_N_per_m", 1001.0}, {"stiffness_max_N_per_m", 50001.0}};
  expected["protection"] = {
      {"enabled", false}, {"contact_threshold_N", 1.1}, {"soft_force_limit_N", 20.1}, {"hard_force_limit_N", 30.1},
      {"integral_limit_N", 19.9}, {"integral_zone_N", 3.1}, {"max_velocity", SixJson(0.051)},
      {"approach_speed_m_per_s", 0.0101}, {"max_reading_age_s", 0.0251}, {"force_band_N", 5.1},
      {"max_out_of_band_time_s", 0.51}, {"retract_speed_m_per_s", 0.052}, {"retract_distance_m", 0.021}};
  expected["contact"] = {{"enabled", false}, {"tare_time_s", 0.11}, {"confirm_ticks", 4}, {"damping_ratio", 0.81},
                         {"prior_spread_m", 3.1e-5}, {"tracking_budget_N", 1.1}, {"unresolved_slope", 0.21}};
  EXPECT_EQ(j, expected) << j.dump();
  // 4 top-level values, 4 gains, 5 of the plant, 13 of the protection, 7 of the contact.
  EXPECT_EQ(test::CountLeaves(j), 4u + 4u + 5u + 13u + 7u) << j.dump();
}

TEST(SimulationOptionsJson, RecordsEveryFieldWithItsValue) {
  SimulationOptions o;
  auto& [environment, robot, sensor] = o;
  auto& [stiffness, friction, bonded, tool_radius] = environment;
  std::tie(stiffness, friction, bonded, tool_radius) = std::make_tuple(5002.0, 0.31, true, 0.0052);
  auto& [lag, delay_cycles] = robot;
  std::tie(lag, delay_cycles) = std::make_tuple(0.0041, 2);
  auto& [noise_std, bias, seed, nan_from, stale_from, spike_probability, spike_magnitude, dropout_probability] = sensor;
  std::tie(noise_std, bias, seed, nan_from, spike_probability, spike_magnitude, dropout_probability) =
      std::make_tuple(0.33, Six(1.5), 41, 1.25, 0.011, 7.5, 0.021);
  stale_from.reset();
  const json j = ToJson(o);
  json expected;
  expected["environment"] = {{"stiffness_N_per_m", 5002.0}, {"friction", 0.31}, {"bonded", true},
                             {"tool_radius_m", 0.0052}};
  expected["robot"] = {{"lag_s", 0.0041}, {"delay_cycles", 2}};
  expected["sensor"] = {{"noise_std_N", 0.33}, {"bias", SixJson(1.5)}, {"seed", 41}, {"nan_from_s", 1.25},
                        {"stale_from_s", nullptr}, {"spike_probability", 0.011}, {"spike_magnitude_N", 7.5},
                        {"dropout_probability", 0.021}};
  EXPECT_EQ(j, expected) << j.dump();
  EXPECT_EQ(test::CountLeaves(j), 4u + 2u + 8u) << j.dump();
}

}  // namespace
}  // namespace glide::control
