// Uniform hash grid for fixed-radius neighbour queries.

#include "surface/point_grid.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace glide::internal {
namespace {
// The cell edge is the reach times this: two coordinates less than `reach` apart then lie in
// the same or adjacent cells also after the rounding of x / edge.
constexpr double kEdgeMargin = 1.0 + 1e-6;
// Cell coordinates are clamped to +/- this (finite but huge positions share the outermost
// cells; clamping keeps neighbours within one cell of each other).
constexpr double kMaxCell = 1e15;
}  // namespace

PointGrid::PointGrid(const Eigen::Matrix3Xd& points, double reach) : points_(points), reach_(reach) {
  if (!(std::isfinite(reach) && reach > 0.0)) {
    throw std::invalid_argument(fmt::format("PointGrid: reach {} m; expected a finite number > 0", reach));
  }
  inverse_edge_ = 1.0 / (reach * kEdgeMargin);
  for (Eigen::Index i = 0; i < points.cols(); ++i) cells_[CellOf(points.col(i))].push_back(i);
}

std::size_t PointGrid::CellHash::operator()(const Cell& c) const noexcept {
  std::size_t h = 0;
  for (std::int64_t v : c) h = h * 0x9E3779B97F4A7C15ULL + static_cast<std::size_t>(v);
  return h;
}

PointGrid::Cell PointGrid::CellOf(const Eigen::Vector3d& p) const {
  Cell c;
  for (int k = 0; k < 3; ++k) {
    c[static_cast<std::size_t>(k)] =
        static_cast<std::int64_t>(std::clamp(std::floor(p[k] * inverse_edge_), -kMaxCell, kMaxCell));
  }
  return c;
}

std::vector<Eigen::Index> PointGrid::Candidates(const Eigen::Vector3d& p) const {
  const Cell centre = CellOf(p);
  std::vector<Eigen::Index> out;
  for (std::int64_t dx = -1; dx <= 1; ++dx) {
    for (std::int64_t dy = -1; dy <= 1; ++dy) {
      for (std::int64_t dz = -1; dz <= 1; ++dz) {
        const auto it = cells_.find({centre[0] + dx, centre[1] + dy, centre[2] + dz});
        if (it != cells_.end()) out.insert(out.end(), it->second.begin(), it->second.end());
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<Eigen::Index> PointGrid::Within(const Eigen::Vector3d& p, double radius) const {
  if (!(radius <= reach_)) {
    throw std::invalid_argument(
        fmt::format("PointGrid::Within: radius {} m beyond the grid's reach {} m", radius, reach_));
  }
  std::vector<Eigen::Index> out = Candidates(p);
  const double r2 = radius * radius;
  std::erase_if(out, [&](Eigen::Index j) { return (points_.col(j) - p).squaredNorm() > r2; });
  return out;
}

}  // namespace glide::internal
