// glide run's options are recorded whole in its files' provenance: every field of RunOptions
// under its own name, each nested struct as its own ToJson gives it, and the keys run.json
// recorded before the nested records were whole with their values.

#include <set>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/pipeline/run.h"
#include "control/options_json.h"
#include "planning/plan_summary.h"
#include "tests/support/json_leaves.h"

namespace glide {
namespace {

using nlohmann::json;

TEST(RunOptionsJson, RecordsEveryFieldThroughItsStructsOwnJson) {
  RunOptions o;
  // Every field of RunOptions: a field added stops this compiling until it is named here
  // and its key is checked below.
  auto& [from, to, points, tool_radius, truth, overwrite, perception, fit, reconstruction, metrics, lmds, integration,
         gate, controller, simulation, loop, region, coverage, program] = o;
  from = Eigen::Vector3d(0.31, -0.11, 0.41);
  tool_radius = 0.0054;
  truth = "truth.ply";
  overwrite = true;
  points.height_m = 0.057;
  perception.voxel_size = 0.0035;
  perception.plane_distance = 0.0075;
  fit.max_points = 1234;
  reconstruction.beta = 0.51;
  metrics.band_m = 0.0052;
  lmds.kappa = 0.22;
  lmds.v = 21.0;
  integration.max_steps = 4321;
  gate.tolerance = 0.0014;
  controller.period = 0.004;
  simulation.environment.stiffness = 4999.0;
  simulation.sensor.noise_std = 0.29;
  simulation.sensor.seed = 17;
  loop.hold_time = 0.9;
  region = "disc:0.025";
  coverage.stepover = 0.004;
  program.feed = 0.03;
  const json j = o.ToJson();

  std::set<std::string> keys;
  for (const auto& [key, value] : j.items()) keys.insert(key);
  EXPECT_EQ(keys, (std::set<std::string>{"from", "to", "points", "tool_radius_m", "truth", "overwrite", "perception",
                                         "fit", "reconstruction", "metrics", "lmds", "integration", "gate",
                                         "controller", "simulation", "loop", "region", "coverage", "program"}));
  EXPECT_EQ(j.at("region"), "disc:0.025");
  EXPECT_EQ(j.at("coverage"), coverage.ToJson());
  EXPECT_EQ(j.at("coverage").at("stepover_m"), 0.004);
  EXPECT_EQ(j.at("program"), program.ToJson());
  EXPECT_EQ(j.at("program").at("feed_m_per_s"), 0.03);
  EXPECT_EQ(j.at("from"), json::array({0.31, -0.11, 0.41}));
  EXPECT_TRUE(j.at("to").is_null());
  EXPECT_EQ(j.at("tool_radius_m"), 0.0054);
  EXPECT_EQ(j.at("truth"), "truth.ply");
  EXPECT_EQ(j.at("overwrite"), true);
  EXPECT_EQ(j.at("points"), points.ToJson());
  EXPECT_EQ(j.at("fit"), fit.ToJson());
  EXPECT_EQ(j.at("reconstruction"), reconstruction.ToJson());
  EXPECT_EQ(j.at("metrics"), metrics.ToJson());
  EXPECT_EQ(j.at("integration"), ToJson(integration));
  EXPECT_EQ(j.at("gate"), ToJson(gate));
  EXPECT_EQ(j.at("controller"), control::ToJson(controller));
  EXPECT_EQ(j.at("loop"), loop.ToJson());

  // The nested records with run.json's earlier keys beside them.
  json perception_json = perception.ToJson();
  perception_json["voxel_size_m"] = 0.0035;
  perception_json["plane_distance_m"] = 0.0075;
  EXPECT_EQ(j.at("perception"), perception_json);
  json lmds_json = ToJson(lmds);
  lmds_json["kappa"] = 0.22;
  lmds_json["v"] = 21.0;
  EXPECT_EQ(j.at("lmds"), lmds_json);
  json simulation_json = control::ToJson(simulation);
  simulation_json["stiffness_N_per_m"] = 4999.0;
  simulation_json["noise_N"] = 0.29;
  simulation_json["seed"] = 17;
  EXPECT_EQ(j.at("simulation"), simulation_json);
  // And the other keys run.json recorded, with their values.
  EXPECT_EQ(j.at("fit").at("max_points"), 1234);
  EXPECT_EQ(j.at("fit").at("preset"), "auto");
  EXPECT_EQ(j.at("integration").at("max_steps"), 4321);
  EXPECT_EQ(j.at("gate").at("tolerance_m"), 0.0014);
  EXPECT_EQ(j.at("controller").at("kind"), "iaac");
  EXPECT_EQ(j.at("controller").at("period_s"), 0.004);
  EXPECT_EQ(j.at("loop").at("hold_s"), 0.9);
}

TEST(ClosedLoopOptionsJson, RecordsEveryFieldWithItsValue) {
  ClosedLoopOptions o;
  auto& [desired_force, max_duration, arrival_tolerance, hold_time] = o;
  desired_force = 9.5;
  max_duration = 29.0;
  arrival_tolerance = 0.0012;
  hold_time = 1.1;
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"desired_force_N", 9.5}, {"max_duration_s", 29.0}, {"arrival_tolerance_m", 0.0012},
                     {"hold_s", 1.1}}));
  EXPECT_EQ(test::CountLeaves(j), 4u);
}

TEST(CoverageOptionsJson, RecordsEveryFieldWithItsValue) {
  CoverageOptions o;
  auto& [footprint_radius, stepover, pattern, raster_dir, tool_radius, sample_spacing, trace_step, max_samples] = o;
  footprint_radius = 0.006;
  stepover = 0.004;
  pattern = CoveragePattern::kSpiral;
  raster_dir = Eigen::Vector3d(0.0, 1.0, 0.5);
  tool_radius = 0.003;
  sample_spacing = 0.0015;
  trace_step = 0.0008;
  max_samples = 1000;
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"footprint_radius_m", 0.006}, {"stepover_m", 0.004}, {"pattern", "spiral"},
                     {"raster_dir", {0.0, 1.0, 0.5}}, {"tool_radius_m", 0.003}, {"sample_spacing_m", 0.0015},
                     {"trace_step_m", 0.0008}, {"max_samples", 1000}}));
  EXPECT_EQ(test::CountLeaves(j), 8u);
}

TEST(ProgramOptionsJson, RecordsEveryFieldWithItsValue) {
  ProgramOptions o;
  auto& [feed, lead, start_height, feed_headroom, retract_height, retract_speed] = o;
  feed = 0.03;
  lead = 0.004;
  start_height = 3e-4;
  feed_headroom = 1.7;
  retract_height = 0.02;
  retract_speed = 0.015;
  const json j = o.ToJson();
  EXPECT_EQ(j, (json{{"feed_m_per_s", 0.03}, {"lead_m", 0.004}, {"start_height_m", 3e-4}, {"feed_headroom", 1.7},
                     {"retract_height_m", 0.02}, {"retract_speed_m_per_s", 0.015}}));
  EXPECT_EQ(test::CountLeaves(j), 6u);
}

}  // namespace
}  // namespace glide
