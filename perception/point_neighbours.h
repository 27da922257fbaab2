#pragma once
// glide::internal: exact neighbour queries on a small point set, every query of a batch in
// one call of FLANN's kd-tree, and PCL's statistical outlier removal on top of them.
//
// Why not pcl::search::KdTree: it queries FLANN one point at a time, and each of FLANN's
// queries enters an OpenMP parallel region, which costs more than the search itself on a
// cloud of a thousand points (3.5 of the 18 ms of the benchmark frame's chain); a batch
// enters it once. And PCL's StatisticalOutlierRemoval builds its own tree, so a second query
// on the same points needs a second tree; one PointNeighbours serves both.
//
// The index is the one PCL builds (KDTreeSingleIndex, 15 points a leaf, exact search, the
// L2_Simple distance), so the squared distances are PCL's, bit for bit.

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace glide::internal {

class PointNeighbours {
 public:
  /// Indexes a copy of the finite points of `points` (3 x N); non-finite ones are left out.
  explicit PointNeighbours(const Eigen::Matrix3Xf& points);
  ~PointNeighbours();
  PointNeighbours(const PointNeighbours&) = delete;
  PointNeighbours& operator=(const PointNeighbours&) = delete;

  /// For each column of `queries` (3 x M), the squared distances to its k nearest indexed
  /// points (a query among them if it is one), ascending: row j of the M x k result. A query
  /// with a non-finite coordinate gets a row of NaN. k must not exceed size().
  [[nodiscard]] Eigen::MatrixXf NearestSquaredDistances(const Eigen::Matrix3Xf& queries, int k) const;

  /// For each column of `queries`, how many indexed points lie at a squared distance below
  /// `squared_radius` (a query among them if it is one); 0 for a non-finite query.
  [[nodiscard]] std::vector<int> CountsWithin(const Eigen::Matrix3Xf& queries, float squared_radius) const;

  [[nodiscard]] int size() const;

 private:
  struct Index;
  std::unique_ptr<Index> index_;
};

/// pcl::StatisticalOutlierRemoval's kept set (1 = kept) on the points (3 x N), computed as
/// PCL 1.13 computes it: a point's statistic is the mean of the square roots of the squared
/// distances to its `mean_k` nearest other points (double sum, stored as float); points
/// with a non-finite coordinate get 0 and do not count as valid; threshold = mean +
/// stddev_mul * stddev over the valid points (variance from the double sums of the
/// statistics and of their float squares). A point is kept unless its statistic exceeds the
/// threshold. `neighbours` indexes the same points, which number more than mean_k.
std::vector<std::uint8_t> StatisticalOutlierInliers(const Eigen::Matrix3Xf& points, const PointNeighbours& neighbours,
                                                    int mean_k, double stddev_mul);

}  // namespace glide::internal
