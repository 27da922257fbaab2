#pragma once
// A uniform hash grid over a point set for fixed-radius neighbour queries: the neighbour loops
// of the fit in O(n k) instead of O(n^2), with the same neighbour sets as a loop over all
// points (the exact distance test is the caller's, on the candidates the grid returns).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace glide::internal {

class PointGrid {
 public:
  /// Bins the columns of `points` (3 x N [m], finite) into cubic cells of edge `reach`
  /// (slightly more, see point_grid.cc). `points` must outlive the grid.
  /// @throws std::invalid_argument unless reach > 0 and finite.
  PointGrid(const Eigen::Matrix3Xd& points, double reach);

  /// The indices of the points in the 27 cells around p, ascending: every point nearer to p
  /// than `reach` is among them (and others may be).
  [[nodiscard]] std::vector<Eigen::Index> Candidates(const Eigen::Vector3d& p) const;

  /// The points j with (points.col(j) - p).squaredNorm() <= radius^2, ascending; radius <= reach.
  /// @throws std::invalid_argument when radius > reach.
  [[nodiscard]] std::vector<Eigen::Index> Within(const Eigen::Vector3d& p, double radius) const;

 private:
  using Cell = std::array<std::int64_t, 3>;
  struct CellHash {
    std::size_t operator()(const Cell& c) const noexcept;
  };
  [[nodiscard]] Cell CellOf(const Eigen::Vector3d& p) const;

  const Eigen::Matrix3Xd& points_;
  double reach_;
  double inverse_edge_;
  std::unordered_map<Cell, std::vector<Eigen::Index>, CellHash> cells_;
};

}  // namespace glide::internal
