// FitOptions: every option checked on its own, the message naming the option; every option
// recorded in the model file's JSON.
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/svr_fit.h"
#include "tests/support/json_leaves.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

void ExpectRefused(const std::function<void(FitOptions&)>& set, const std::string& option) {
  FitOptions options;
  set(options);
  try {
    ValidateFitOptions(options);
    ADD_FAILURE() << option << ": accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(option + " ", 0), 0u) << e.what();
  }
}

TEST(ValidateFitOptions, AcceptsTheDefaultsAndEachOverrideInRange) {
  FitOptions options;
  EXPECT_NO_THROW(ValidateFitOptions(options));
  options.sigma = 0.03;
  options.C = 10.0;
  options.epsilon = 0.0;
  options.fine_sigma = 0.01;
  options.offsets = {0.01, 0.02};
  options.shell_heights = std::vector<double>{};
  EXPECT_NO_THROW(ValidateFitOptions(options));
}

TEST(ValidateFitOptions, RefusesANegativeZeroOrNonFiniteValueNamingItsOption) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  ExpectRefused([](FitOptions& o) { o.sigma = -1.0; }, "--sigma");
  ExpectRefused([&](FitOptions& o) { o.sigma = nan; }, "--sigma");
  ExpectRefused([](FitOptions& o) { o.C = 0.0; }, "--C");
  ExpectRefused([&](FitOptions& o) { o.epsilon = inf; }, "--epsilon");
  ExpectRefused([](FitOptions& o) { o.fine_sigma = 0.0; }, "--fine-sigma");
  ExpectRefused([](FitOptions& o) { o.offsets = {0.01, -0.01}; }, "--offset");
  ExpectRefused([](FitOptions& o) { o.shell_heights = std::vector<double>{0.0}; }, "--shell");
  ExpectRefused([](FitOptions& o) { o.time_budget_s = 0.0; }, "--time-budget");
  ExpectRefused([](FitOptions& o) { o.max_points = 5; }, "--max-points");
  ExpectRefused([&](FitOptions& o) { o.min_gradient_norm = nan; }, "--min-gradient-norm");
}

TEST(ValidateFitOptions, RefusesAFineSigmaWithoutAFineLevel) {
  FitOptions options;
  options.fine_sigma = 0.01;
  options.fine_levels = false;
  EXPECT_THROW(ValidateFitOptions(options), InputError);
}

// Every field of FitOptions, each with a value none of the others has. The structured binding
// names them all: a field added to FitOptions stops this compiling until it is added here and
// to ToJson.
FitOptions DistinctiveOptions() {
  FitOptions o;
  auto& [preset, sigma, C, epsilon, fine_levels, fine_sigma, split_pieces, offsets, shell_heights, time_budget_s,
         max_points, seed, min_gradient_norm, solver_tolerance] = o;
  preset = FieldPreset::kAuto;
  sigma = 0.0711;
  C = 7.22;
  epsilon = 0.000733;
  fine_levels = true;
  fine_sigma = 0.0144;
  split_pieces = false;
  offsets = {0.0155};
  shell_heights = std::vector<double>{0.0366};
  time_budget_s = 0.777;
  max_points = 288;
  seed = 99;
  min_gradient_norm = 0.0611;
  solver_tolerance = 0.00122;
  return o;
}

TEST(FitOptionsJson, RecordsEveryOptionWithItsValue) {
  const FitOptions o = DistinctiveOptions();
  ResolvedFitValues resolved;
  resolved.coarse = {*o.sigma, *o.C, *o.epsilon};
  resolved.fine = {{*o.fine_sigma, 1.5, 0.0002}};
  resolved.offsets = o.offsets;
  resolved.shell_heights = *o.shell_heights;
  const nlohmann::json j = ToJson(o, resolved);
  EXPECT_EQ(j.at("preset"), "auto");
  EXPECT_EQ(j.at("sigma_m"), 0.0711);
  EXPECT_EQ(j.at("C"), 7.22);
  EXPECT_EQ(j.at("epsilon_m"), 0.000733);
  EXPECT_EQ(j.at("fine_levels"), true);
  EXPECT_EQ(j.at("fine_sigma_m"), 0.0144);
  EXPECT_EQ(j.at("split_pieces"), false);
  EXPECT_EQ(j.at("offsets_m"), nlohmann::json({0.0155}));
  EXPECT_EQ(j.at("shell_heights_m"), nlohmann::json({0.0366}));
  EXPECT_EQ(j.at("time_budget_s"), 0.777);
  EXPECT_EQ(j.at("max_points"), 288);
  EXPECT_EQ(j.at("seed"), 99);
  EXPECT_EQ(j.at("min_gradient_norm"), 0.0611);
  EXPECT_EQ(j.at("solver_tolerance"), 0.00122);
  EXPECT_EQ(j.at("work_budget"), 0.777 * kReferenceWorkPerSecond);
  EXPECT_EQ(j.at("consistent_offset_labels"), true);
  ASSERT_EQ(j.at("levels").size(), 2u);
  EXPECT_EQ(j.at("levels")[1].at("sigma_m"), 0.0144);
  EXPECT_EQ(j.size(), 17u) << j.dump();
}

TEST(FitOptionsJson, RecordsEveryOptionAsGiven) {
  const FitOptions o = DistinctiveOptions();
  const nlohmann::json j = o.ToJson();
  const nlohmann::json expected = {
      {"preset", "auto"}, {"sigma_m", 0.0711}, {"C", 7.22}, {"epsilon_m", 0.000733}, {"fine_levels", true},
      {"fine_sigma_m", 0.0144}, {"split_pieces", false}, {"offsets_m", nlohmann::json::array({0.0155})},
      {"shell_heights_m", nlohmann::json::array({0.0366})}, {"time_budget_s", 0.777}, {"max_points", 288},
      {"seed", 99}, {"min_gradient_norm", 0.0611}, {"solver_tolerance", 0.00122}};
  EXPECT_EQ(j, expected) << j.dump();
  EXPECT_EQ(test::CountLeaves(j), 14u);
  // Unset optionals are null; the model file's record (below) gives what the fit chose.
  const nlohmann::json defaults = FitOptions{}.ToJson();
  EXPECT_TRUE(defaults.at("sigma_m").is_null());
  EXPECT_TRUE(defaults.at("shell_heights_m").is_null());
}

TEST(FitOptionsJson, ThePaperPresetRecordsTheSwitchesAsTheyTookEffect) {
  FitOptions o;
  o.preset = FieldPreset::kPaper;
  const nlohmann::json j = ToJson(o, {});
  EXPECT_EQ(j.at("preset"), "paper");
  EXPECT_EQ(j.at("fine_levels"), false);
  EXPECT_EQ(j.at("split_pieces"), false);
  EXPECT_EQ(j.at("consistent_offset_labels"), false);
  EXPECT_TRUE(j.at("fine_sigma_m").is_null());
}

TEST(FitOptionsJson, AFitRecordsItsOptionsAsResolved) {
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u);
  FitOptions o = DistinctiveOptions();
  o.fine_sigma.reset();
  o.time_budget_s = 0.05;
  const FieldFit fit = FitDistanceField(cloud, o, "wave");
  EXPECT_EQ(fit.options, ToJson(o, {fit.params, fit.fine_params, fit.offsets, fit.shell_heights}));
  EXPECT_EQ(fit.options.at("sigma_m"), 0.0711);
  EXPECT_EQ(fit.options.at("offsets_m"), nlohmann::json({0.0155}));
}

}  // namespace
}  // namespace glide
