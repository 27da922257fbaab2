// Neighbour queries on FLANN's kd-tree, batched, and PCL's statistical outlier removal.

#include "perception/point_neighbours.h"

#include <flann/flann.hpp>

#include <cmath>
#include <cstddef>
#include <limits>

namespace glide::internal {
namespace {

using Tree = flann::Index<flann::L2_Simple<float>>;

// PCL's KdTreeFLANN: exact search (unlimited checks, eps 0), results sorted.
flann::SearchParams ExactSearch() {
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  params.cores = 1;
  return params;
}

// The finite columns of `queries`, row-major (FLANN's layout), and their column numbers.
struct Queries {
  std::vector<float> xyz;
  std::vector<Eigen::Index> columns;

  explicit Queries(const Eigen::Matrix3Xf& queries) {
    for (Eigen::Index j = 0; j < queries.cols(); ++j) {
      if (!queries.col(j).allFinite()) continue;
      xyz.insert(xyz.end(), queries.col(j).data(), queries.col(j).data() + 3);
      columns.push_back(j);
    }
  }
  [[nodiscard]] flann::Matrix<float> Matrix() { return {xyz.data(), columns.size(), 3}; }
};

}  // namespace

struct PointNeighbours::Index {
  std::vector<float> xyz;  // the finite points, row-major: FLANN keeps a pointer to them
  std::unique_ptr<Tree> tree;
};

PointNeighbours::PointNeighbours(const Eigen::Matrix3Xf& points) : index_(std::make_unique<Index>()) {
  index_->xyz = Queries(points).xyz;
  if (index_->xyz.empty()) return;
  index_->tree = std::make_unique<Tree>(flann::Matrix<float>(index_->xyz.data(), index_->xyz.size() / 3, 3),
                                        flann::KDTreeSingleIndexParams(15));
  index_->tree->buildIndex();
}

PointNeighbours::~PointNeighbours() = default;

int PointNeighbours::size() const { return static_cast<int>(index_->xyz.size() / 3); }

Eigen::MatrixXf PointNeighbours::NearestSquaredDistances(const Eigen::Matrix3Xf& queries, int k) const {
  Eigen::MatrixXf out = Eigen::MatrixXf::Constant(queries.cols(), k, std::numeric_limits<float>::quiet_NaN());
  Queries finite(queries);
  if (finite.columns.empty() || k <= 0 || !index_->tree) return out;
  const std::size_t m = finite.columns.size();
  std::vector<int> indices(m * static_cast<std::size_t>(k));
  std::vector<float> distances(m * static_cast<std::size_t>(k));
  flann::Matrix<int> index_matrix(indices.data(), m, static_cast<std::size_t>(k));
  flann::Matrix<float> distance_matrix(distances.data(), m, static_cast<std::size_t>(k));
  index_->tree->knnSearch(finite.Matrix(), index_matrix, distance_matrix, static_cast<std::size_t>(k), ExactSearch());
  for (std::size_t q = 0; q < m; ++q) {
    for (int c = 0; c < k; ++c) out(finite.columns[q], c) = distance_matrix[q][c];
  }
  return out;
}

std::vector<int> PointNeighbours::CountsWithin(const Eigen::Matrix3Xf& queries, float squared_radius) const {
  std::vector<int> counts(static_cast<std::size_t>(queries.cols()), 0);
  Queries finite(queries);
  if (finite.columns.empty() || !index_->tree) return counts;
  std::vector<std::vector<int>> indices;
  std::vector<std::vector<float>> distances;
  flann::SearchParams params = ExactSearch();
  params.max_neighbors = -1;  // all of them
  index_->tree->radiusSearch(finite.Matrix(), indices, distances, squared_radius, params);
  for (std::size_t q = 0; q < finite.columns.size(); ++q) {
    counts[static_cast<std::size_t>(finite.columns[q])] = static_cast<int>(indices[q].size());
  }
  return counts;
}

std::vector<std::uint8_t> StatisticalOutlierInliers(const Eigen::Matrix3Xf& points, const PointNeighbours& neighbours,
                                                    int mean_k, double stddev_mul) {
  const auto n = static_cast<std::size_t>(points.cols());
  // One more than mean_k: the point itself is the nearest.
  const Eigen::MatrixXf nearest = neighbours.NearestSquaredDistances(points, mean_k + 1);
  std::vector<float> distances(n, 0.0f);
  int valid_distances = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    if (!points.col(row).allFinite()) continue;
    double dist_sum = 0.0;
    for (int k = 1; k < mean_k + 1; ++k) dist_sum += std::sqrt(static_cast<double>(nearest(row, k)));
    distances[i] = static_cast<float>(dist_sum / mean_k);
    ++valid_distances;
  }
  double sum = 0.0;
  double sq_sum = 0.0;
  for (const float distance : distances) {
    sum += distance;
    sq_sum += distance * distance;  // a float product, as PCL's
  }
  const double mean = sum / static_cast<double>(valid_distances);
  const double variance =
      (sq_sum - sum * sum / static_cast<double>(valid_distances)) / (static_cast<double>(valid_distances) - 1);
  const double threshold = mean + stddev_mul * std::sqrt(variance);
  std::vector<std::uint8_t> keep(n, 0);
  for (std::size_t i = 0; i < n; ++i) keep[i] = distances[i] > threshold ? 0 : 1;
  return keep;
}

}  // namespace glide::internal
