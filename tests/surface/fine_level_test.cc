// The fine level: crease distances against a loop over all pairs, the sigmas it tries, and
// its work budget.

#include "surface/fine_level.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tests/surface/field_test_shapes.h"

namespace glide::internal {
namespace {

// A roof: two planes meeting at 90 deg along the y axis, normals (+/-1, 0, 1) / sqrt 2.
SurfaceCloud Roof() {
  std::vector<Eigen::Vector3d> p, n;
  for (int ix = -15; ix <= 15; ++ix) {
    for (int iy = -15; iy <= 15; ++iy) {
      const double x = 0.005 * ix;
      p.emplace_back(x, 0.005 * iy, -std::abs(x));
      n.push_back(Eigen::Vector3d(x > 0 ? 1.0 : x < 0 ? -1.0 : 0.0, 0.0, 1.0).normalized());
    }
  }
  return ValidatedSurface(test::CloudFromPoints(p, n), "roof");
}

std::vector<double> BruteForceCreaseDistances(const TrainingSet& set) {
  const Eigen::Index m = set.surface_normals.cols();
  std::vector<Eigen::Vector3d> position(static_cast<std::size_t>(m));
  std::vector<bool> seen(static_cast<std::size_t>(m), false);
  for (Eigen::Index i = 0; i < set.x.cols(); ++i) {
    const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
    if (j >= 0 && !seen[static_cast<std::size_t>(j)]) {
      seen[static_cast<std::size_t>(j)] = true;
      position[static_cast<std::size_t>(j)] = set.x.col(i);
    }
  }
  std::vector<double> d(static_cast<std::size_t>(m), std::numeric_limits<double>::infinity());
  for (Eigen::Index j = 0; j < m; ++j) {
    for (Eigen::Index i = 0; i < m; ++i) {
      if (set.surface_normals.col(i).dot(set.surface_normals.col(j)) >= 0.7071067811865476 /* cos 45 deg */) continue;
      d[static_cast<std::size_t>(j)] =
          std::min(d[static_cast<std::size_t>(j)],
                   (position[static_cast<std::size_t>(i)] - position[static_cast<std::size_t>(j)]).norm());
    }
  }
  return d;
}

TEST(FineLevel, CreaseDistancesEqualTheLoopOverAllPairsBelowTheReach) {
  TrainingOptions options;
  options.max_surface_points = 500;
  const TrainingSet set = BuildTrainingSet(Roof(), options);
  const std::vector<double> all = BruteForceCreaseDistances(set);
  ASSERT_EQ(all.size(), static_cast<std::size_t>(set.surface_normals.cols()));
  for (double reach : {0.004, 0.02, 0.05, 1.0}) {
    const std::vector<double> near = CreaseDistances(set, reach);
    ASSERT_EQ(near.size(), all.size());
    Eigen::Index finite = 0;
    for (std::size_t j = 0; j < all.size(); ++j) {
      if (all[j] < reach) {
        EXPECT_EQ(near[j], all[j]) << "reach " << reach << " point " << j;
        ++finite;
      } else {
        EXPECT_TRUE(std::isinf(near[j])) << "reach " << reach << " point " << j;
      }
    }
    if (reach >= 0.02) {
      EXPECT_GT(finite, 0) << "the roof's ridge is a crease";
    }
  }
}

TEST(FineLevel, FineSigmasAreTheSetOneOrCoarseFractionsNotBelowTheSpacing) {
  TrainingSet set;
  set.spacing = 0.015;  // the voxel edge: 0.06 / 5 is narrower
  CloudScale scale;
  scale.spacing = 0.002;
  FitOptions options;
  EXPECT_EQ(FineSigmas(set, 0.06, scale, options), (std::vector<double>{0.06 * (1.0 / 2.0), 0.06 * (1.0 / 3.0)}));
  set.spacing = 0.001;
  scale.spacing = 0.013;  // the cloud's spacing when it is the larger
  EXPECT_EQ(FineSigmas(set, 0.06, scale, options).size(), 2u);
  options.fine_sigma = 0.004;
  EXPECT_EQ(FineSigmas(set, 0.06, scale, options), std::vector<double>{0.004});
}

TEST(FineLevel, NoWorkLeftTriesNothing) {
  TrainingOptions training;
  training.max_surface_points = 300;
  const SurfaceCloud roof = Roof();
  const TrainingSet set = BuildTrainingSet(roof, training);
  const DistanceField coarse = TrainField(set, {0.05, 0.3, 0.0005});
  std::vector<FitCandidate> candidates;
  const FineChoice none = FineLevel(coarse, set, 0.05, EstimateScale(roof), FitOptions{}, 0.0, candidates);
  EXPECT_FALSE(none.chosen);
  EXPECT_TRUE(candidates.empty());
  EXPECT_EQ(none.work, 0.0);
  const FineChoice some = FineLevel(coarse, set, 0.05, EstimateScale(roof), FitOptions{},
                                    std::numeric_limits<double>::infinity(), candidates);
  EXPECT_FALSE(candidates.empty());
  double work = 0.0;
  for (const FitCandidate& c : candidates) {
    EXPECT_EQ(c.level, 1);
    work += c.work;
  }
  EXPECT_EQ(some.work, work);
}

}  // namespace
}  // namespace glide::internal
