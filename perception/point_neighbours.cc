#include "perception/point_neighbours.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

namespace glide::internal {
namespace {

// Points per leaf at most: a leaf's points are scanned one by one.
constexpr int kLeafPoints = 8;

// Squared distance as FLANN's L2_Simple sums it: ((0 + dx^2) + dy^2) + dz^2 in float.
inline float SquaredDistance(const float* q, const float* p) {
  const float dx = q[0] - p[0];
  const float dy = q[1] - p[1];
  const float dz = q[2] - p[2];
  float d = dx * dx;
  d += dy * dy;
  d += dz * dz;
  return d;
}

}  // namespace

PointKdTree::PointKdTree(const Eigen::Matrix3Xf& points) {
  std::vector<int> finite;
  finite.reserve(static_cast<std::size_t>(points.cols()));
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (points.col(i).allFinite()) finite.push_back(static_cast<int>(i));
  }
  xyz_.resize(finite.size());
  for (std::size_t j = 0; j < finite.size(); ++j) {
    for (int a = 0; a < 3; ++a) xyz_[j][static_cast<std::size_t>(a)] = points(a, finite[j]);
  }
  if (finite.empty()) return;
  nodes_.reserve(2 * finite.size() / kLeafPoints + 2);
  Build(0, static_cast<int>(finite.size()));
}

// Splits [begin, end) at the median of its widest axis; xyz_ is permuted in place.
int PointKdTree::Build(int begin, int end) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{begin, end});
  if (end - begin <= kLeafPoints) return id;
  float lo[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), std::numeric_limits<float>::max()};
  float hi[3] = {std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest(),
                 std::numeric_limits<float>::lowest()};
  for (int i = begin; i < end; ++i) {
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], xyz_[static_cast<std::size_t>(i)][static_cast<std::size_t>(a)]);
      hi[a] = std::max(hi[a], xyz_[static_cast<std::size_t>(i)][static_cast<std::size_t>(a)]);
    }
  }
  int axis = 0;
  for (int a = 1; a < 3; ++a) {
    if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;
  }
  const int mid = begin + (end - begin) / 2;
  const auto first = xyz_.begin();
  std::nth_element(first + begin, first + mid, first + end,
                   [axis](const std::array<float, 3>& a, const std::array<float, 3>& b) { return a[axis] < b[axis]; });
  const float split = xyz_[static_cast<std::size_t>(mid)][static_cast<std::size_t>(axis)];  // [begin, mid) <= split <= [mid, end)
  const int left = Build(begin, mid);
  const int right = Build(mid, end);
  Node& node = nodes_[static_cast<std::size_t>(id)];
  node.left = left;
  node.right = right;
  node.axis = axis;
  node.split = split;
  return id;
}

// Pruning: `gap` holds, per axis, how far q lies outside the node's cell (0 inside), and
// BoxBound sums their squares as SquaredDistance sums a point's terms. Every point of the
// cell has each |coordinate difference| at least its gap, and rounding is monotonic, so
// its SquaredDistance is at least the bound, also in float: a cell whose bound reaches the
// current k-th distance (the radius) holds nothing that would enter the list (count).
inline float BoxBound(const float* gap) {
  float d = gap[0] * gap[0];
  d += gap[1] * gap[1];
  d += gap[2] * gap[2];
  return d;
}

void PointKdTree::Nearest(int id, const float* q, float* gap, std::vector<float>& best) const {
  const Node& node = nodes_[static_cast<std::size_t>(id)];
  if (node.left < 0) {
    const std::size_t last = best.size() - 1;
    for (int i = node.begin; i < node.end; ++i) {
      const float d = SquaredDistance(q, xyz_[static_cast<std::size_t>(i)].data());
      if (!(d < best[last])) continue;
      // Insertion into the ascending list without branches (the last one drops out): each
      // entry becomes the larger of its lower neighbour and the smaller of itself and d.
      for (std::size_t j = last; j > 0; --j) best[j] = std::max(best[j - 1], std::min(best[j], d));
      best[0] = std::min(best[0], d);
    }
    return;
  }
  const float diff = q[node.axis] - node.split;
  const int near = diff <= 0.0f ? node.left : node.right;
  const int far = diff <= 0.0f ? node.right : node.left;
  Nearest(near, q, gap, best);
  const float saved = gap[node.axis];
  gap[node.axis] = std::abs(diff);  // the far cell starts at the split plane
  if (BoxBound(gap) < best.back()) Nearest(far, q, gap, best);
  gap[node.axis] = saved;
}

int PointKdTree::Count(int id, const float* q, float squared_radius, float* gap) const {
  const Node& node = nodes_[static_cast<std::size_t>(id)];
  if (node.left < 0) {
    int count = 0;
    for (int i = node.begin; i < node.end; ++i) {
      count += SquaredDistance(q, xyz_[static_cast<std::size_t>(i)].data()) < squared_radius ? 1 : 0;
    }
    return count;
  }
  const float diff = q[node.axis] - node.split;
  const int near = diff <= 0.0f ? node.left : node.right;
  const int far = diff <= 0.0f ? node.right : node.left;
  int count = Count(near, q, squared_radius, gap);
  const float saved = gap[node.axis];
  gap[node.axis] = std::abs(diff);
  if (BoxBound(gap) < squared_radius) count += Count(far, q, squared_radius, gap);
  gap[node.axis] = saved;
  return count;
}

void PointKdTree::NearestSquaredDistances(const Eigen::Vector3f& q, int k, std::vector<float>& out) const {
  out.clear();
  if (nodes_.empty() || k <= 0 || !q.allFinite()) return;
  // As FLANN's result set: k slots at the largest float, a distance enters when below the last.
  out.assign(static_cast<std::size_t>(k), std::numeric_limits<float>::max());
  float gap[3] = {0.0f, 0.0f, 0.0f};
  Nearest(0, q.data(), gap, out);
  out.resize(std::min<std::size_t>(out.size(), xyz_.size()));
}

int PointKdTree::CountWithin(const Eigen::Vector3f& q, float squared_radius) const {
  if (nodes_.empty() || !q.allFinite()) return 0;
  float gap[3] = {0.0f, 0.0f, 0.0f};
  return Count(0, q.data(), squared_radius, gap);
}

std::vector<std::uint8_t> StatisticalOutlierInliers(const Eigen::Matrix3Xf& points, const PointKdTree& tree,
                                                    int mean_k, double stddev_mul) {
  const auto n = static_cast<std::size_t>(points.cols());
  std::vector<float> distances(n, 0.0f);
  std::vector<float> nearest;
  int valid_distances = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f q = points.col(static_cast<Eigen::Index>(i));
    if (!q.allFinite()) continue;
    tree.NearestSquaredDistances(q, mean_k + 1, nearest);  // one more: the point itself is among them
    if (nearest.empty()) continue;
    double dist_sum = 0.0;
    for (int k = 1; k < mean_k + 1 && k < static_cast<int>(nearest.size()); ++k) {
      dist_sum += std::sqrt(static_cast<double>(nearest[static_cast<std::size_t>(k)]));
    }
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
