#include "surface/level_set.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

// Kuhn triangulation of the unit cube: corner c has offset (c & 1, (c >> 1) & 1, (c >> 2) & 1);
// each tetrahedron walks 0 -> +a -> +a+b -> 7 for one permutation (a, b, c) of the axes.
constexpr std::array<std::array<int, 4>, 6> kTetrahedra = {{
    {0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7},
}};

}  // namespace

TriangleMesh ExtractLevelSet(const BatchScalarFunction& f, const Eigen::AlignedBox3d& box, double step_m, double iso,
                             long long max_cells) {
  if (box.isEmpty() || !box.min().allFinite() || !box.max().allFinite()) {
    throw InputError("ExtractLevelSet: the box is empty or not finite");
  }
  if (!(step_m > 0.0) || !std::isfinite(step_m)) {
    throw InputError(fmt::format("ExtractLevelSet: step {} m must be a positive finite number", step_m));
  }
  const Eigen::Vector3d extent = box.sizes();
  double step = step_m;
  auto cells_for = [&](double h) {
    long long cells = 1;
    for (int a = 0; a < 3; ++a) cells *= std::max<long long>(1, static_cast<long long>(std::ceil(extent(a) / h)));
    return cells;
  };
  while (cells_for(step) > max_cells) step *= 1.25;
  std::array<int, 3> n{};  // grid points per axis
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, static_cast<int>(std::ceil(extent(a) / step))) + 1;
  const auto index = [&](int i, int j, int k) {
    return static_cast<std::int64_t>(k) * n[0] * n[1] + static_cast<std::int64_t>(j) * n[0] + i;
  };
  const std::int64_t total = static_cast<std::int64_t>(n[0]) * n[1] * n[2];
  auto position = [&](std::int64_t id) {
    const int i = static_cast<int>(id % n[0]);
    const int j = static_cast<int>((id / n[0]) % n[1]);
    const int k = static_cast<int>(id / (static_cast<std::int64_t>(n[0]) * n[1]));
    return Eigen::Vector3d(box.min().x() + std::min(i * step, extent.x()),
                           box.min().y() + std::min(j * step, extent.y()),
                           box.min().z() + std::min(k * step, extent.z()));
  };

  // Sample the function slab by slab (bounded memory for the batch call).
  Eigen::VectorXd values(total);
  const std::int64_t slab = static_cast<std::int64_t>(n[0]) * n[1];
  Eigen::Matrix3Xd points(3, slab);
  Eigen::VectorXd slab_values;
  for (int k = 0; k < n[2]; ++k) {
    for (std::int64_t s = 0; s < slab; ++s) points.col(s) = position(k * slab + s);
    f(points, slab_values);
    if (slab_values.size() != slab) throw Error("ExtractLevelSet: the function returned the wrong number of values");
    values.segment(k * slab, slab) = slab_values.array() - iso;
  }

  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::unordered_map<std::uint64_t, int> edge_vertex;
  auto vertex_on = [&](std::int64_t a, std::int64_t b) {
    if (a > b) std::swap(a, b);
    const std::uint64_t key = static_cast<std::uint64_t>(a) * static_cast<std::uint64_t>(total) +
                              static_cast<std::uint64_t>(b);
    const auto found = edge_vertex.find(key);
    if (found != edge_vertex.end()) return found->second;
    const double va = values(a), vb = values(b);
    const double t = std::clamp(va / (va - vb), 0.0, 1.0);
    vertices.push_back(position(a) + t * (position(b) - position(a)));
    const int id = static_cast<int>(vertices.size()) - 1;
    edge_vertex.emplace(key, id);
    return id;
  };
  // Winds (a, b, c) so its normal points from the negative side toward the positive one.
  auto emit = [&](int a, int b, int c, const Eigen::Vector3d& toward_positive) {
    const Eigen::Vector3d normal = (vertices[b] - vertices[a]).cross(vertices[c] - vertices[a]);
    if (normal.squaredNorm() == 0.0) return;  // degenerate (the surface passes through a grid point)
    if (normal.dot(toward_positive) < 0.0) std::swap(b, c);
    triangles.emplace_back(a, b, c);
  };

  for (int k = 0; k + 1 < n[2]; ++k) {
    for (int j = 0; j + 1 < n[1]; ++j) {
      for (int i = 0; i + 1 < n[0]; ++i) {
        std::array<std::int64_t, 8> corner{};
        int positive = 0;
        for (int c = 0; c < 8; ++c) {
          corner[c] = index(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          positive += values(corner[c]) >= 0.0 ? 1 : 0;
        }
        if (positive == 0 || positive == 8) continue;
        for (const auto& tet : kTetrahedra) {
          std::array<std::int64_t, 4> pos{}, neg{};
          int np = 0, nn = 0;
          for (int c : tet) {
            if (values(corner[c]) >= 0.0) {
              pos[np++] = corner[c];
            } else {
              neg[nn++] = corner[c];
            }
          }
          if (np == 0 || nn == 0) continue;
          Eigen::Vector3d centre_pos = Eigen::Vector3d::Zero(), centre_neg = Eigen::Vector3d::Zero();
          for (int q = 0; q < np; ++q) centre_pos += position(pos[q]) / np;
          for (int q = 0; q < nn; ++q) centre_neg += position(neg[q]) / nn;
          const Eigen::Vector3d toward_positive = centre_pos - centre_neg;
          if (np == 1 || nn == 1) {
            const std::int64_t lone = np == 1 ? pos[0] : neg[0];
            const auto& others = np == 1 ? neg : pos;
            emit(vertex_on(lone, others[0]), vertex_on(lone, others[1]), vertex_on(lone, others[2]), toward_positive);
          } else {
            // Quad through the four cut edges, in cyclic order p0n0, p0n1, p1n1, p1n0.
            const int q0 = vertex_on(pos[0], neg[0]), q1 = vertex_on(pos[0], neg[1]);
            const int q2 = vertex_on(pos[1], neg[1]), q3 = vertex_on(pos[1], neg[0]);
            emit(q0, q1, q2, toward_positive);
            emit(q0, q2, q3, toward_positive);
          }
        }
      }
    }
  }

  TriangleMesh mesh;
  mesh.vertices.resize(3, static_cast<Eigen::Index>(vertices.size()));
  for (std::size_t v = 0; v < vertices.size(); ++v) mesh.vertices.col(static_cast<Eigen::Index>(v)) = vertices[v];
  mesh.triangles.resize(3, static_cast<Eigen::Index>(triangles.size()));
  for (std::size_t t = 0; t < triangles.size(); ++t) mesh.triangles.col(static_cast<Eigen::Index>(t)) = triangles[t];
  return mesh;
}

}  // namespace glide
