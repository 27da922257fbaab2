#include "surface/level_set.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "io/error.h"

namespace glide {
namespace {

// Kuhn triangulation of the unit cube: corner c has offset (c & 1, (c >> 1) & 1, (c >> 2) & 1);
// each tetrahedron walks 0 -> +a -> +a+b -> 7 for one permutation (a, b, c) of the axes.
constexpr std::array<std::array<int, 4>, 6> kTetrahedra = {{
    {0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7},
}};

// The sampling grid: n[a] points along axis a, `step` apart from the box's lower corner,
// the last clamped to the box.
struct Grid {
  std::array<int, 3> n{};
  double step = 0.0;
  Eigen::Vector3d origin;
  Eigen::Vector3d extent;

  [[nodiscard]] std::int64_t Index(int i, int j, int k) const {
    return static_cast<std::int64_t>(k) * n[0] * n[1] + static_cast<std::int64_t>(j) * n[0] + i;
  }
  [[nodiscard]] std::int64_t Total() const { return static_cast<std::int64_t>(n[0]) * n[1] * n[2]; }
  [[nodiscard]] Eigen::Vector3d Position(std::int64_t id) const {
    const int i = static_cast<int>(id % n[0]);
    const int j = static_cast<int>((id / n[0]) % n[1]);
    const int k = static_cast<int>(id / (static_cast<std::int64_t>(n[0]) * n[1]));
    return Eigen::Vector3d(origin.x() + std::min(i * step, extent.x()), origin.y() + std::min(j * step, extent.y()),
                           origin.z() + std::min(k * step, extent.z()));
  }
};

// The grid over `box` with a step of at least step_m, grown by 1.25 at a time until it has
// at most max_cells cells.
Grid MakeGrid(const Eigen::AlignedBox3d& box, double step_m, long long max_cells) {
  Grid g;
  g.origin = box.min();
  g.extent = box.sizes();
  g.step = step_m;
  auto cells_for = [&](double h) {
    long long cells = 1;
    for (int a = 0; a < 3; ++a) cells *= std::max<long long>(1, static_cast<long long>(std::ceil(g.extent(a) / h)));
    return cells;
  };
  while (cells_for(g.step) > max_cells) g.step *= 1.25;
  for (int a = 0; a < 3; ++a) g.n[a] = std::max(1, static_cast<int>(std::ceil(g.extent(a) / g.step))) + 1;
  return g;
}

// f - iso at every grid point, sampled one z slab per call (bounded memory for the batch
// call), the slabs in parallel.
Eigen::VectorXd Sample(const BatchScalarFunction& f, const Grid& g, double iso) {
  Eigen::VectorXd values(g.Total());
  const std::int64_t slab = static_cast<std::int64_t>(g.n[0]) * g.n[1];
  tbb::parallel_for(tbb::blocked_range<int>(0, g.n[2]), [&](const tbb::blocked_range<int>& slabs) {
    Eigen::Matrix3Xd points(3, slab);
    Eigen::VectorXd slab_values;
    for (int k = slabs.begin(); k < slabs.end(); ++k) {
      for (std::int64_t s = 0; s < slab; ++s) points.col(s) = g.Position(k * slab + s);
      f(points, slab_values);
      if (slab_values.size() != slab) throw Error("ExtractLevelSet: the function returned the wrong number of values");
      values.segment(k * slab, slab) = slab_values.array() - iso;
    }
  });
  return values;
}

// Marching tetrahedra over the sampled grid: one vertex per cut grid edge, shared by the
// triangles on either side of it.
class TetrahedraMesher {
 public:
  TetrahedraMesher(const Grid& grid, const Eigen::VectorXd& values) : grid_(grid), values_(values) {}

  // The triangles of cell (i, j, k) (its lower corner).
  void Cell(int i, int j, int k);
  [[nodiscard]] TriangleMesh Mesh() const;

 private:
  void Tetrahedron(const std::array<std::int64_t, 8>& corner, const std::array<int, 4>& tet);
  int VertexOn(std::int64_t a, std::int64_t b);
  void Emit(int a, int b, int c, const Eigen::Vector3d& toward_positive);

  const Grid& grid_;
  const Eigen::VectorXd& values_;
  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3i> triangles_;
  std::unordered_map<std::uint64_t, int> edge_vertex_;
};

int TetrahedraMesher::VertexOn(std::int64_t a, std::int64_t b) {
  if (a > b) std::swap(a, b);
  const std::uint64_t key =
      static_cast<std::uint64_t>(a) * static_cast<std::uint64_t>(grid_.Total()) + static_cast<std::uint64_t>(b);
  const auto found = edge_vertex_.find(key);
  if (found != edge_vertex_.end()) return found->second;
  const double va = values_(a), vb = values_(b);
  const double t = std::clamp(va / (va - vb), 0.0, 1.0);
  vertices_.push_back(grid_.Position(a) + t * (grid_.Position(b) - grid_.Position(a)));
  const int id = static_cast<int>(vertices_.size()) - 1;
  edge_vertex_.emplace(key, id);
  return id;
}

// Winds (a, b, c) so its normal points from the negative side toward the positive one.
void TetrahedraMesher::Emit(int a, int b, int c, const Eigen::Vector3d& toward_positive) {
  const Eigen::Vector3d normal = (vertices_[b] - vertices_[a]).cross(vertices_[c] - vertices_[a]);
  if (normal.squaredNorm() == 0.0) return;  // degenerate (the surface passes through a grid point)
  if (normal.dot(toward_positive) < 0.0) std::swap(b, c);
  triangles_.emplace_back(a, b, c);
}

void TetrahedraMesher::Cell(int i, int j, int k) {
  std::array<std::int64_t, 8> corner{};
  int positive = 0;
  for (int c = 0; c < 8; ++c) {
    corner[c] = grid_.Index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
    positive += values_(corner[c]) >= 0.0 ? 1 : 0;
  }
  if (positive == 0 || positive == 8) return;
  for (const auto& tet : kTetrahedra) Tetrahedron(corner, tet);
}

void TetrahedraMesher::Tetrahedron(const std::array<std::int64_t, 8>& corner, const std::array<int, 4>& tet) {
  std::array<std::int64_t, 4> pos{}, neg{};
  int np = 0, nn = 0;
  for (int c : tet) {
    if (values_(corner[c]) >= 0.0) {
      pos[np++] = corner[c];
    } else {
      neg[nn++] = corner[c];
    }
  }
  if (np == 0 || nn == 0) return;
  Eigen::Vector3d centre_pos = Eigen::Vector3d::Zero(), centre_neg = Eigen::Vector3d::Zero();
  for (int q = 0; q < np; ++q) centre_pos += grid_.Position(pos[q]) / np;
  for (int q = 0; q < nn; ++q) centre_neg += grid_.Position(neg[q]) / nn;
  const Eigen::Vector3d toward_positive = centre_pos - centre_neg;
  if (np == 1 || nn == 1) {
    const std::int64_t lone = np == 1 ? pos[0] : neg[0];
    const auto& others = np == 1 ? neg : pos;
    Emit(VertexOn(lone, others[0]), VertexOn(lone, others[1]), VertexOn(lone, others[2]), toward_positive);
  } else {
    // Quad through the four cut edges, in cyclic order p0n0, p0n1, p1n1, p1n0.
    const int q0 = VertexOn(pos[0], neg[0]), q1 = VertexOn(pos[0], neg[1]);
    const int q2 = VertexOn(pos[1], neg[1]), q3 = VertexOn(pos[1], neg[0]);
    Emit(q0, q1, q2, toward_positive);
    Emit(q0, q2, q3, toward_positive);
  }
}

TriangleMesh TetrahedraMesher::Mesh() const {
  TriangleMesh mesh;
  mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices_.size()));
  for (std::size_t v = 0; v < vertices_.size(); ++v) mesh.vertices.col(static_cast<Eigen::Index>(v)) = vertices_[v];
  mesh.triangles.resize(3, static_cast<Eigen::Index>(triangles_.size()));
  for (std::size_t t = 0; t < triangles_.size(); ++t) mesh.triangles.col(static_cast<Eigen::Index>(t)) = triangles_[t];
  return mesh;
}

}  // namespace

TriangleMesh ExtractLevelSet(const BatchScalarFunction& f, const Eigen::AlignedBox3d& box, double step_m, double iso,
                             long long max_cells) {
  if (box.isEmpty() || !box.min().allFinite() || !box.max().allFinite()) {
    throw InputError("ExtractLevelSet: the box is empty or not finite");
  }
  if (!(step_m > 0.0) || !std::isfinite(step_m)) {
    throw InputError(fmt::format("ExtractLevelSet: step {} m must be a positive finite number", step_m));
  }
  const Grid grid = MakeGrid(box, step_m, max_cells);
  const Eigen::VectorXd values = Sample(f, grid, iso);
  TetrahedraMesher mesher(grid, values);
  for (int k = 0; k + 1 < grid.n[2]; ++k) {
    for (int j = 0; j + 1 < grid.n[1]; ++j) {
      for (int i = 0; i + 1 < grid.n[0]; ++i) mesher.Cell(i, j, k);
    }
  }
  return mesher.Mesh();
}

}  // namespace glide
