// PointGrid: the fixed-radius neighbour sets equal those of a loop over all points.

#include "surface/point_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

namespace glide::internal {
namespace {

std::vector<Eigen::Index> BruteForce(const Eigen::Matrix3Xd& points, const Eigen::Vector3d& p, double radius) {
  std::vector<Eigen::Index> out;
  for (Eigen::Index j = 0; j < points.cols(); ++j) {
    if (!((points.col(j) - p).squaredNorm() > radius * radius)) out.push_back(j);
  }
  return out;
}

TEST(PointGrid, WithinEqualsTheLoopOverAllPointsOnSeededRandomClouds) {
  for (unsigned seed = 1; seed <= 20; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-0.05, 0.05);
    Eigen::Matrix3Xd points(3, 400);
    for (Eigen::Index i = 0; i < points.cols(); ++i) points.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.2 * u(rng));
    // Points exactly on cell boundaries and exactly `reach` apart along an axis.
    const double reach = 0.004 + 0.001 * seed;
    points.col(0) = Eigen::Vector3d(0.0, 0.0, 0.0);
    points.col(1) = Eigen::Vector3d(reach, 0.0, 0.0);
    points.col(2) = Eigen::Vector3d(-reach, 0.0, 0.0);
    const PointGrid grid(points, reach);
    for (Eigen::Index i = 0; i < points.cols(); ++i) {
      const Eigen::Vector3d p = points.col(i);
      EXPECT_EQ(grid.Within(p, reach), BruteForce(points, p, reach)) << "seed " << seed << " point " << i;
      EXPECT_EQ(grid.Within(p, 0.5 * reach), BruteForce(points, p, 0.5 * reach)) << "seed " << seed;
    }
  }
}

TEST(PointGrid, CandidatesAreAscendingAndHoldEveryPointNearerThanTheReach) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3Xd points(3, 300);
  for (Eigen::Index i = 0; i < points.cols(); ++i) points.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng));
  const double reach = 0.3;
  const PointGrid grid(points, reach);
  for (int q = 0; q < 100; ++q) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    const std::vector<Eigen::Index> candidates = grid.Candidates(p);
    EXPECT_TRUE(std::is_sorted(candidates.begin(), candidates.end()));
    for (Eigen::Index j : BruteForce(points, p, reach)) {
      EXPECT_TRUE(std::binary_search(candidates.begin(), candidates.end(), j)) << "query " << q << " point " << j;
    }
  }
}

TEST(PointGrid, RefusesANonPositiveReachAndARadiusBeyondIt) {
  const Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Zero(3, 2);
  EXPECT_THROW(PointGrid(points, 0.0), std::invalid_argument);
  EXPECT_THROW(PointGrid(points, std::nan("")), std::invalid_argument);
  const PointGrid grid(points, 0.01);
  EXPECT_THROW((void)grid.Within(Eigen::Vector3d::Zero(), 0.02), std::invalid_argument);
  EXPECT_EQ(grid.Within(Eigen::Vector3d::Zero(), 0.01).size(), 2u);
}

}  // namespace
}  // namespace glide::internal
