#pragma once
// glide::internal: exact nearest-neighbour queries on a small point set (a kd-tree written
// here) and PCL's statistical outlier removal on top of it.
//
// Why not pcl::search::KdTree: each of its single-point queries enters an OpenMP parallel
// region inside FLANN, which costs more than the search itself on a cloud of a thousand
// points; and PCL's StatisticalOutlierRemoval builds its own tree, so a second query on the
// same points needs a second tree. One PointKdTree serves both.
//
// Distances are squared, in float, summed as FLANN's L2_Simple sums them
// (dx^2, then + dy^2, then + dz^2), so that PCL's statistics come out bit for bit the same.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace glide::internal {

class PointKdTree {
 public:
  /// Keeps a copy of the finite points of `points` (3 x N); non-finite ones are left out.
  explicit PointKdTree(const Eigen::Matrix3Xf& points);

  /// The squared distances from q to its k nearest points of the tree (q itself among them
  /// if it is one), ascending, into `out` (fewer than k if the tree holds fewer).
  void NearestSquaredDistances(const Eigen::Vector3f& q, int k, std::vector<float>& out) const;

  /// How many points of the tree lie at a squared distance below `squared_radius` from q
  /// (q itself among them if it is one).
  [[nodiscard]] int CountWithin(const Eigen::Vector3f& q, float squared_radius) const;

  [[nodiscard]] int size() const { return static_cast<int>(xyz_.size()); }

 private:
  struct Node {
    int begin, end;  // the subtree's points: [begin, end) of xyz_
    int left = -1, right = -1;
    int axis = 0;
    float split = 0.0f;     // left child: coordinate <= split, right: >= split
  };
  int Build(int begin, int end);
  void Nearest(int node, const float* q, float* gap, std::vector<float>& best) const;
  int Count(int node, const float* q, float squared_radius, float* gap) const;

  std::vector<std::array<float, 3>> xyz_;  // the finite points, in the tree's order
  std::vector<Node> nodes_;
};

/// pcl::StatisticalOutlierRemoval's kept set (1 = kept) on the points (3 x N), computed as
/// PCL 1.13 computes it: a point's statistic is the mean of the square roots of the squared
/// distances to its `mean_k` nearest other points (double sum, stored as float); points
/// with a non-finite coordinate get 0 and do not count as valid; threshold = mean +
/// stddev_mul * stddev over the valid points (variance from the double sums of the
/// statistics and of their float squares). A point is kept unless its statistic exceeds the
/// threshold. `tree` holds the same points.
std::vector<std::uint8_t> StatisticalOutlierInliers(const Eigen::Matrix3Xf& points, const PointKdTree& tree,
                                                    int mean_k, double stddev_mul);

}  // namespace glide::internal
