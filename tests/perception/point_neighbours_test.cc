// The neighbour queries of perception/point_neighbours.h against brute force and PCL's
// kd-tree, and its statistical outlier removal against pcl::StatisticalOutlierRemoval's kept set.

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include "perception/point_neighbours.h"

namespace glide::internal {
namespace {

float BruteSquared(const Eigen::Vector3f& q, const Eigen::Vector3f& p) {
  const float dx = q.x() - p.x();
  const float dy = q.y() - p.y();
  const float dz = q.z() - p.z();
  float d = dx * dx;
  d += dy * dy;
  d += dz * dz;
  return d;
}

// A noisy 20 cm x 20 cm patch with a bump, a few far points and a short streak off it.
Eigen::Matrix3Xf PatchWithOutliers(unsigned seed, int side, float noise) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> gauss(0.0f, noise);
  std::uniform_real_distribution<float> uniform(-0.1f, 0.1f);
  std::vector<Eigen::Vector3f> points;
  for (int v = 0; v < side; ++v) {
    for (int u = 0; u < side; ++u) {
      const float x = -0.1f + 0.2f * static_cast<float>(u) / static_cast<float>(side - 1);
      const float y = -0.1f + 0.2f * static_cast<float>(v) / static_cast<float>(side - 1);
      const float z = 0.6f + 0.02f * std::exp(-(x * x + y * y) / 0.002f) + gauss(rng);
      points.emplace_back(x + gauss(rng), y + gauss(rng), z);
    }
  }
  for (int i = 0; i < side; ++i) points.emplace_back(uniform(rng), uniform(rng), 0.6f + 2.0f * std::abs(uniform(rng)));
  for (int i = 0; i < 5; ++i) points.emplace_back(0.05f, 0.05f, 0.62f + 0.004f * static_cast<float>(i));
  Eigen::Matrix3Xf out(3, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) out.col(static_cast<Eigen::Index>(i)) = points[i];
  return out;
}

// Points on an exact 4 mm lattice (many equal distances), some of them twice.
Eigen::Matrix3Xf LatticeWithDuplicates() {
  std::vector<Eigen::Vector3f> points;
  for (int v = 0; v < 30; ++v) {
    for (int u = 0; u < 30; ++u) {
      points.emplace_back(0.004f * static_cast<float>(u), 0.004f * static_cast<float>(v), 0.5f + 0.004f * static_cast<float>((u * v) % 3));
      if ((u + v) % 7 == 0) points.push_back(points.back());
    }
  }
  points.emplace_back(0.3f, 0.3f, 0.9f);
  Eigen::Matrix3Xf out(3, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) out.col(static_cast<Eigen::Index>(i)) = points[i];
  return out;
}

std::shared_ptr<pcl::PointCloud<pcl::PointNormal>> ToPcl(const Eigen::Matrix3Xf& points) {
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointNormal>>();
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    pcl::PointNormal p;
    p.getVector3fMap() = points.col(i);
    p.normal_x = p.normal_y = p.normal_z = p.curvature = 0.0f;
    cloud->push_back(p);
  }
  return cloud;
}

std::vector<std::uint8_t> PclKept(const Eigen::Matrix3Xf& points, int mean_k, double stddev_mul) {
  pcl::StatisticalOutlierRemoval<pcl::PointNormal> sor;
  sor.setInputCloud(ToPcl(points));
  sor.setMeanK(mean_k);
  sor.setStddevMulThresh(stddev_mul);
  pcl::Indices kept;
  sor.filter(kept);
  std::vector<std::uint8_t> keep(static_cast<std::size_t>(points.cols()), 0);
  for (const auto k : kept) keep[static_cast<std::size_t>(k)] = 1;
  return keep;
}

TEST(StatisticalOutlierKdTree, NearestAndCountMatchBruteForce) {
  const Eigen::Matrix3Xf points = PatchWithOutliers(7, 40, 0.001f);
  const PointNeighbours neighbours(points);
  ASSERT_EQ(neighbours.size(), points.cols());
  std::vector<Eigen::Index> picked;
  for (Eigen::Index i = 0; i < points.cols(); i += 13) picked.push_back(i);
  Eigen::Matrix3Xf queries(3, static_cast<Eigen::Index>(picked.size()));
  for (std::size_t q = 0; q < picked.size(); ++q) {
    const Eigen::Index i = picked[q];
    queries.col(static_cast<Eigen::Index>(q)) =
        points.col(i) + Eigen::Vector3f(0.0005f, -0.0003f, 0.0f) * static_cast<float>(i % 2);
  }
  const Eigen::MatrixXf nearest = neighbours.NearestSquaredDistances(queries, 17);
  ASSERT_EQ(nearest.rows(), queries.cols());
  ASSERT_EQ(nearest.cols(), 17);
  std::vector<float> all;
  for (Eigen::Index q = 0; q < queries.cols(); ++q) {
    all.clear();
    for (Eigen::Index j = 0; j < points.cols(); ++j) all.push_back(BruteSquared(queries.col(q), points.col(j)));
    std::sort(all.begin(), all.end());
    for (int k = 0; k < 17; ++k) EXPECT_EQ(nearest(q, k), all[static_cast<std::size_t>(k)]) << "query " << q << " rank " << k;
  }
  for (const float r2 : {1e-6f, 6.4e-5f, 1e-3f}) {
    const std::vector<int> counts = neighbours.CountsWithin(queries, r2);
    for (Eigen::Index q = 0; q < queries.cols(); ++q) {
      all.clear();
      for (Eigen::Index j = 0; j < points.cols(); ++j) all.push_back(BruteSquared(queries.col(q), points.col(j)));
      const auto expected = std::count_if(all.begin(), all.end(), [r2](float d) { return d < r2; });
      EXPECT_EQ(counts[static_cast<std::size_t>(q)], expected) << "query " << q << " r2 " << r2;
    }
  }
}

TEST(StatisticalOutlierKdTree, DistancesAreBitIdenticalToPclKdTree) {
  const Eigen::Matrix3Xf points = LatticeWithDuplicates();
  const auto cloud = ToPcl(points);
  pcl::search::KdTree<pcl::PointNormal> pcl_tree;
  pcl_tree.setInputCloud(cloud);
  const PointNeighbours neighbours(points);
  const Eigen::MatrixXf nearest = neighbours.NearestSquaredDistances(points, 17);
  const float radius = 0.008f;
  const std::vector<int> counts =
      neighbours.CountsWithin(points, static_cast<float>(static_cast<double>(radius) * radius));
  pcl::Indices indices;
  std::vector<float> pcl_distances;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    ASSERT_EQ(pcl_tree.nearestKSearch((*cloud)[static_cast<std::size_t>(i)], 17, indices, pcl_distances), 17);
    for (int k = 0; k < 17; ++k) ASSERT_EQ(nearest(i, k), pcl_distances[static_cast<std::size_t>(k)]) << "point " << i;
    const int pcl_count = pcl_tree.radiusSearch((*cloud)[static_cast<std::size_t>(i)], radius, indices, pcl_distances);
    EXPECT_EQ(counts[static_cast<std::size_t>(i)], pcl_count) << "point " << i;
  }
}

TEST(StatisticalOutlierKdTree, NonFinitePointsAreLeftOut) {
  Eigen::Matrix3Xf points = PatchWithOutliers(3, 10, 0.001f);
  points(0, 4) = std::numeric_limits<float>::quiet_NaN();
  const PointNeighbours neighbours(points);
  EXPECT_EQ(neighbours.size(), points.cols() - 1);
  const Eigen::MatrixXf nearest = neighbours.NearestSquaredDistances(points, 5);
  EXPECT_TRUE(nearest.row(4).array().isNaN().all());
  EXPECT_TRUE(nearest.row(5).allFinite());
  EXPECT_EQ(neighbours.CountsWithin(points, 1.0f)[4], 0);
}

TEST(StatisticalOutlierKdTree, KeptSetIsPclStatisticalOutlierRemovals) {
  struct Case {
    Eigen::Matrix3Xf points;
    const char* name;
  };
  const std::vector<Case> cases = {{PatchWithOutliers(1, 33, 0.001f), "patch 33x33, 1 mm noise"},
                                   {PatchWithOutliers(2, 100, 0.0005f), "patch 100x100, 0.5 mm noise"},
                                   {PatchWithOutliers(3, 12, 0.003f), "patch 12x12, 3 mm noise"},
                                   {LatticeWithDuplicates(), "lattice with duplicates"}};
  for (const auto& c : cases) {
    for (const int k : {4, 16, 30}) {
      for (const double mul : {0.5, 1.0, 2.0}) {
        const PointNeighbours neighbours(c.points);
        const std::vector<std::uint8_t> ours = StatisticalOutlierInliers(c.points, neighbours, k, mul);
        const std::vector<std::uint8_t> pcl_kept = PclKept(c.points, k, mul);
        ASSERT_EQ(ours.size(), pcl_kept.size());
        long long removed = 0;
        for (std::size_t i = 0; i < ours.size(); ++i) {
          EXPECT_EQ(ours[i], pcl_kept[i]) << c.name << ", k " << k << ", mul " << mul << ", point " << i;
          removed += 1 - pcl_kept[i];
        }
        EXPECT_GT(removed, 0) << c.name << ", k " << k << ", mul " << mul;  // the comparison has something to compare
      }
    }
  }
}

}  // namespace
}  // namespace glide::internal
