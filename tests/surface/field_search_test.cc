// auto's hyper-parameter search: the grid, the parameters it resolves, and the work budget.

#include "surface/field_search.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tests/surface/field_test_shapes.h"

namespace glide::internal {
namespace {

SurfaceCloud Wave() { return ValidatedSurface(test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u), "wave"); }

TEST(FieldSearch, LabelScaleCAndNoiseEpsilonFollowTheirFormulas) {
  Eigen::VectorXd y(4);
  y << -0.02, 0.0, 0.01, 0.03;
  const double mean = 0.005;
  const double sd = std::sqrt((0.025 * 0.025 + 0.005 * 0.005 + 0.005 * 0.005 + 0.025 * 0.025) / 4.0);
  EXPECT_NEAR(LabelScaleC(y), std::max(std::abs(mean + 3.0 * sd), std::abs(mean - 3.0 * sd)), 1e-15);
  EXPECT_NEAR(NoiseEpsilon(0.001, 1000), 3.0 * 0.001 * std::sqrt(std::log(1000.0) / 1000.0), 1e-18);
  EXPECT_DOUBLE_EQ(NoiseEpsilon(0.001, 1), NoiseEpsilon(0.001, 3));  // at least 3 samples
}

TEST(FieldSearch, ThePaperGridIsOnePointWithThePapersParameters) {
  FitOptions options;
  options.preset = FieldPreset::kPaper;
  const SurfaceCloud surface = Wave();
  const CloudScale scale = EstimateScale(surface);
  const SearchGrid grid = MakeSearchGrid(options, scale);
  EXPECT_EQ(grid.size(), 1u);
  EXPECT_EQ(grid.sigmas, std::vector<double>{0.2});
  EXPECT_EQ(grid.offset_sets.front(), (std::vector<double>{0.02, 0.05}));
  TrainingOptions training;
  training.offsets = grid.First().offsets;
  const SvrParameters p = ResolveParameters(grid.First(), grid, options, scale, BuildTrainingSet(surface, training));
  EXPECT_EQ(p.sigma, 0.2);
  EXPECT_EQ(p.C, 100.0);
  EXPECT_EQ(p.epsilon, 0.01);
}

TEST(FieldSearch, TheAutoSigmaLadderStepsBy1Point6FromTwentyCentimetresDown) {
  const CloudScale scale = EstimateScale(Wave());
  const SearchGrid grid = MakeSearchGrid(FitOptions{}, scale);
  ASSERT_GE(grid.sigmas.size(), 2u);
  for (std::size_t k = 0; k < grid.sigmas.size(); ++k) {
    EXPECT_LE(grid.sigmas[k], 0.2);
    EXPECT_GT(grid.sigmas[k], 0.025);
    EXPECT_LE(grid.sigmas[k], 2.0 * scale.extent);
    if (k > 0) {
      EXPECT_NEAR(grid.sigmas[k - 1] / grid.sigmas[k], 1.6, 1e-12);
    }
  }
  EXPECT_EQ(grid.c_factors, (std::vector<double>{3.0, 1.0, 10.0}));
  EXPECT_EQ(grid.epsilon_factors, (std::vector<double>{3.0, 1.0}));
  const double offset = grid.offset_sets.front().front();
  EXPECT_GE(offset, 0.01);
  EXPECT_LE(offset, 0.03);
}

TEST(FieldSearch, OptionsThatAreSetReplaceTheirAxis) {
  FitOptions options;
  options.sigma = 0.05;
  options.C = 2.0;
  options.offsets = {0.015};
  const SearchGrid grid = MakeSearchGrid(options, EstimateScale(Wave()));
  EXPECT_EQ(grid.sigmas, std::vector<double>{0.05});
  EXPECT_EQ(grid.c_factors, std::vector<double>{1.0});
  EXPECT_TRUE(grid.fixed_c);
  EXPECT_FALSE(grid.fixed_epsilon);
  EXPECT_EQ(grid.offset_sets, std::vector<std::vector<double>>{{0.015}});
  EXPECT_EQ(grid.size(), 2u);  // the epsilon factors are left
}

TEST(FieldSearch, TheFirstCandidateIsAlwaysTriedAndTheSpentWorkIsTheCandidatesSum) {
  const SurfaceCloud surface = Wave();
  const CloudScale scale = EstimateScale(surface);
  FitOptions options;
  options.max_points = 300;
  const SearchGrid grid = MakeSearchGrid(options, scale);
  TrainingOptions training;
  training.max_surface_points = options.max_points;
  for (double total : {1.0, 1e12}) {
    WorkBudget budget{total, 0.0};
    const SearchResult r = SearchParameters(surface, training, grid, options, scale, budget);
    ASSERT_FALSE(r.candidates.empty());
    double sum = 0.0;
    for (const FitCandidate& c : r.candidates) sum += c.work;
    EXPECT_EQ(budget.spent, sum);
    if (total == 1.0) {
      EXPECT_EQ(r.candidates.size(), 1u) << "a tiny budget affords the first candidate only";
    } else {
      // Every sigma, one refinement or two, then two more C factors and one epsilon factor.
      EXPECT_GE(r.candidates.size(), grid.sigmas.size() + 3);
    }
    const FitCandidate* best = nullptr;
    for (const FitCandidate& c : r.candidates) {
      if (c.params.sigma == r.best.sigma && c.work == r.best_work) best = &c;
    }
    EXPECT_NE(best, nullptr) << "the best is one of the candidates";
  }
}

TEST(FieldSearch, TheFinalFitShrinksToWhatTheBudgetLeavesButNotBelowTheSearchSize) {
  SearchResult r;
  r.search_points = 600;
  r.best_work = 1e6;
  EXPECT_EQ(FinalSurfacePoints(r, WorkBudget{1e9, 0.0}, 1500), 1500);
  // sqrt(4e6 / 1e6) = 2: twice the search's points.
  EXPECT_EQ(FinalSurfacePoints(r, WorkBudget{5e6, 1e6}, 1500), 1200);
  EXPECT_EQ(FinalSurfacePoints(r, WorkBudget{1e6, 2e6}, 1500), 600);
}

}  // namespace
}  // namespace glide::internal
