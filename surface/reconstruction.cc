#include "surface/reconstruction.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <vector>

#include <CGAL/Advancing_front_surface_reconstruction.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/compute_average_spacing.h>
#include <CGAL/jet_smooth_point_set.h>
#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Facet = std::array<std::size_t, 3>;

constexpr int kMinPoints = 20;

// AFSR priority that rejects facets whose perimeter exceeds a bound (CGAL's own
// reconstruction example), so the front does not bridge holes or the patch's border.
struct PerimeterBound {
  double bound;
  template <typename AdvancingFront, typename CellHandle>
  double operator()(const AdvancingFront& adv, CellHandle& c, const int& index) const {
    const auto& p1 = c->vertex((index + 1) % 4)->point();
    const auto& p2 = c->vertex((index + 2) % 4)->point();
    const auto& p3 = c->vertex((index + 3) % 4)->point();
    double d = std::sqrt(CGAL::squared_distance(p1, p2));
    if (d > bound) return adv.infinity();
    d += std::sqrt(CGAL::squared_distance(p2, p3));
    if (d > bound) return adv.infinity();
    d += std::sqrt(CGAL::squared_distance(p1, p3));
    if (d > bound) return adv.infinity();
    return adv.smallest_radius_delaunay_sphere(c, index);
  }
};

// Robust noise level: median RMS residual of local plane fits (k = 16) over at most
// 2,000 points. CGAL has no such estimator; it is a few lines over its kd-tree.
double EstimateNoise(const std::vector<Point>& points) {
  using Traits = CGAL::Search_traits_3<Kernel>;
  using Search = CGAL::Orthogonal_k_neighbor_search<Traits>;
  const Search::Tree tree(points.begin(), points.end());
  const int k = std::min<int>(16, static_cast<int>(points.size()));
  const std::size_t stride = std::max<std::size_t>(1, points.size() / 2000);
  std::vector<double> residuals;
  for (std::size_t i = 0; i < points.size(); i += stride) {
    const Search search(tree, points[i], static_cast<unsigned>(k));
    Eigen::Matrix<double, 3, Eigen::Dynamic> nb(3, k);
    int n = 0;
    for (const auto& hit : search) {
      nb.col(n++) = Eigen::Vector3d(hit.first.x(), hit.first.y(), hit.first.z());
    }
    if (n < 4) continue;
    const auto used = nb.leftCols(n);
    const Eigen::Vector3d mean = used.rowwise().mean();
    const Eigen::Matrix3Xd centred = used.colwise() - mean;
    const Eigen::Matrix3d covariance = centred * centred.transpose() / n;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance, Eigen::EigenvaluesOnly);
    residuals.push_back(std::sqrt(std::max(0.0, solver.eigenvalues()(0))));
  }
  if (residuals.empty()) return 0.0;
  auto mid = residuals.begin() + static_cast<std::ptrdiff_t>(residuals.size() / 2);
  std::nth_element(residuals.begin(), mid, residuals.end());
  return *mid;
}

// Orients every connected component consistently (faces sharing an edge traverse it in
// opposite directions), then flips the component where most of its faces disagree with
// the input normals. AFSR's output is an orientable surface but its facet order is not
// guaranteed to follow the normals.
void OrientFaces(std::vector<Facet>& facets, const std::vector<Eigen::Vector3d>& positions,
                 const std::vector<Eigen::Vector3d>& normals) {
  const std::size_t f_count = facets.size();
  auto edge_key = [](std::size_t a, std::size_t b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | static_cast<std::uint64_t>(std::max(a, b));
  };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> edge_faces;
  edge_faces.reserve(f_count * 2);
  for (std::size_t f = 0; f < f_count; ++f) {
    for (int e = 0; e < 3; ++e) edge_faces[edge_key(facets[f][e], facets[f][(e + 1) % 3])].push_back(f);
  }
  auto has_directed = [](const Facet& t, std::size_t a, std::size_t b) {
    for (int e = 0; e < 3; ++e) {
      if (t[e] == a && t[(e + 1) % 3] == b) return true;
    }
    return false;
  };
  auto agreement = [&](const Facet& t) {
    const Eigen::Vector3d n = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    return n.dot(normals[t[0]] + normals[t[1]] + normals[t[2]]);
  };
  std::vector<char> visited(f_count, 0);
  for (std::size_t seed = 0; seed < f_count; ++seed) {
    if (visited[seed]) continue;
    std::vector<std::size_t> component;
    std::queue<std::size_t> queue;
    queue.push(seed);
    visited[seed] = 1;
    while (!queue.empty()) {
      const std::size_t f = queue.front();
      queue.pop();
      component.push_back(f);
      for (int e = 0; e < 3; ++e) {
        const std::size_t a = facets[f][e], b = facets[f][(e + 1) % 3];
        const auto& around = edge_faces[edge_key(a, b)];
        if (around.size() != 2) continue;  // border or non-manifold edge: do not propagate
        for (std::size_t g : around) {
          if (g == f || visited[g]) continue;
          // A consistent neighbour traverses the shared edge as b -> a.
          if (has_directed(facets[g], a, b)) std::swap(facets[g][1], facets[g][2]);
          visited[g] = 1;
          queue.push(g);
        }
      }
    }
    double votes = 0.0;
    for (std::size_t f : component) votes += agreement(facets[f]) >= 0.0 ? 1.0 : -1.0;
    if (votes < 0.0) {
      for (std::size_t f : component) std::swap(facets[f][1], facets[f][2]);
    }
  }
}

}  // namespace

int CountFlippedFaces(const TriangleMesh& mesh, const Eigen::Matrix3Xd& vertex_normals) {
  if (vertex_normals.cols() != mesh.vertices.cols()) {
    throw InputError(fmt::format("CountFlippedFaces: {} vertex normals for {} vertices", vertex_normals.cols(),
                                 mesh.vertices.cols()));
  }
  int flipped = 0;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    const auto t = mesh.triangles.col(f);
    const Eigen::Vector3d n = (mesh.vertices.col(t(1)) - mesh.vertices.col(t(0)))
                                  .cross(mesh.vertices.col(t(2)) - mesh.vertices.col(t(0)));
    const Eigen::Vector3d m = vertex_normals.col(t(0)) + vertex_normals.col(t(1)) + vertex_normals.col(t(2));
    if (n.dot(m) < 0.0) ++flipped;
  }
  return flipped;
}

namespace {

// A usable point of the cloud and its unit normal.
struct Entry {
  Eigen::Vector3d p, n;
};

// Finite points with finite, non-zero normals (NaN is "no reading" only in an organized
// cloud), sorted, exact duplicates dropped (the Delaunay triangulation under AFSR would merge
// them). @throws InputError on a non-finite entry of an unorganized cloud or too few points.
std::vector<Entry> UsableEntries(const SurfaceCloud& cloud, const char* what) {
  std::vector<Entry> entries;
  entries.reserve(static_cast<std::size_t>(cloud.size()));
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = cloud.points.col(i);
    const Eigen::Vector3d n = cloud.normals.col(i);
    if (!p.allFinite()) {
      if (cloud.organized()) continue;
      throw InputError(fmt::format("{}: point {} is not finite ({}, {}, {})", what, i, p.x(), p.y(), p.z()));
    }
    if (!n.allFinite() || n.norm() < 1e-9) {
      if (cloud.organized()) continue;
      throw InputError(fmt::format("{}: normal {} is not a finite non-zero vector", what, i));
    }
    entries.push_back({p, n.normalized()});
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    return std::lexicographical_compare(a.p.data(), a.p.data() + 3, b.p.data(), b.p.data() + 3);
  });
  entries.erase(std::unique(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.p == b.p; }),
                entries.end());
  if (static_cast<int>(entries.size()) < kMinPoints) {
    throw InputError(fmt::format("{}: {} usable points, at least {} are needed to reconstruct a surface", what,
                                 entries.size(), kMinPoints));
  }
  return entries;
}

// The jet smoothing's neighbour count: options.smoothing_neighbors, or the count that brings
// the noise to the target residual, at most one less than the points.
int SmoothingNeighbours(const ReconstructionOptions& options, const Reconstruction& result, std::size_t points,
                        const char* what) {
  int k = 0;
  if (options.smoothing_neighbors) {
    k = *options.smoothing_neighbors;
    if (k < 6) throw InputError(fmt::format("{}: smoothing_neighbors {} is below 6", what, k));
  } else {
    // A degree-2 jet fits 6 coefficients; with k neighbours the residual noise is about
    // noise * sqrt(6 / k). Cap: the neighbourhood radius ~ spacing * sqrt(k / pi).
    const double ratio = result.noise_estimate_m / options.target_residual_noise_m;
    const double wanted = 6.0 * ratio * ratio;
    const double cap = M_PI * std::pow(options.max_smoothing_radius_m / result.average_spacing_m, 2.0);
    k = static_cast<int>(std::lround(std::clamp(wanted, 12.0, std::max(12.0, cap))));
  }
  return std::min(k, static_cast<int>(points) - 1);
}

// AFSR's facets of `points`, in a canonical order. AFSR returns the same surface from run to
// run but in an order (and windings) that follow its triangulation's memory layout, which
// differs between runs. Everything sampled from the mesh later (the vs_reference figures)
// would differ with it: indices ascending within a facet, facets sorted; OrientFaces then
// sets the windings from that order alone.
std::vector<Facet> AdvancingFrontFacets(const std::vector<Point>& points, const ReconstructionOptions& options,
                                        double average_spacing, const char* what) {
  std::vector<Facet> facets;
  const PerimeterBound priority{options.max_perimeter_spacings * average_spacing};
  CGAL::advancing_front_surface_reconstruction(points.begin(), points.end(), std::back_inserter(facets), priority,
                                               options.radius_ratio_bound, options.beta);
  if (facets.empty()) {
    throw InputError(fmt::format("{}: the reconstruction found no surface in {} points (collinear or too sparse?)",
                                 what, points.size()));
  }
  for (auto& t : facets) std::sort(t.begin(), t.end());
  std::sort(facets.begin(), facets.end());
  return facets;
}

// result.mesh and result.vertex_normals: the vertices that carry a facet, in index order.
void CompactMesh(const std::vector<Facet>& facets, const std::vector<Eigen::Vector3d>& positions,
                 const std::vector<Eigen::Vector3d>& normals, Reconstruction& result) {
  std::vector<int> remap(positions.size(), -1);
  int v_count = 0;
  for (const auto& t : facets) {
    for (std::size_t v : t) {
      if (remap[v] < 0) remap[v] = v_count++;
    }
  }
  result.mesh.vertices.resize(3, v_count);
  result.vertex_normals.resize(3, v_count);
  for (std::size_t i = 0; i < positions.size(); ++i) {
    if (remap[i] < 0) continue;
    result.mesh.vertices.col(remap[i]) = positions[i];
    result.vertex_normals.col(remap[i]) = normals[i];
  }
  result.mesh.triangles.resize(3, static_cast<Eigen::Index>(facets.size()));
  for (std::size_t f = 0; f < facets.size(); ++f) {
    for (int c = 0; c < 3; ++c) result.mesh.triangles(c, static_cast<Eigen::Index>(f)) = remap[facets[f][c]];
  }
}

}  // namespace

Reconstruction ReconstructSurface(const SurfaceCloud& cloud, const ReconstructionOptions& options, const char* what) {
  if (cloud.size() == 0) throw InputError(fmt::format("{}: the cloud is empty, nothing to reconstruct", what));
  if (!cloud.has_normals()) {
    throw InputError(fmt::format("{}: reconstruction needs outward normals, the cloud has none", what));
  }
  const std::vector<Entry> entries = UsableEntries(cloud, what);
  std::vector<Point> points;
  points.reserve(entries.size());
  for (const auto& e : entries) points.emplace_back(e.p.x(), e.p.y(), e.p.z());

  Reconstruction result;
  result.points_used = static_cast<int>(points.size());
  const int spacing_k = std::clamp(options.spacing_neighbors, 1, static_cast<int>(points.size()) - 1);
  result.average_spacing_m = CGAL::compute_average_spacing<CGAL::Sequential_tag>(points, spacing_k);
  if (!(result.average_spacing_m > 0.0)) {
    throw InputError(fmt::format("{}: the points have no spread (average spacing 0)", what));
  }
  result.noise_estimate_m = EstimateNoise(points);
  if (options.smooth) {
    const int k = SmoothingNeighbours(options, result, points.size(), what);
    CGAL::jet_smooth_point_set<CGAL::Sequential_tag>(points, static_cast<unsigned>(k));
    result.smoothing_neighbors = k;
  }
  std::vector<Facet> facets = AdvancingFrontFacets(points, options, result.average_spacing_m, what);

  std::vector<Eigen::Vector3d> positions(points.size()), normals(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    positions[i] = Eigen::Vector3d(points[i].x(), points[i].y(), points[i].z());
    normals[i] = entries[i].n;
  }
  OrientFaces(facets, positions, normals);
  // A face that still points against its vertices' normals after its component was
  // oriented is folded over its neighbours (AFSR on noisy points makes a few): drop it.
  const std::size_t before = facets.size();
  std::erase_if(facets, [&](const Facet& t) {
    const Eigen::Vector3d n = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    return n.dot(normals[t[0]] + normals[t[1]] + normals[t[2]]) < 0.0;
  });
  result.folded_faces_removed = static_cast<int>(before - facets.size());
  if (facets.empty()) {
    throw InputError(fmt::format("{}: every reconstructed face points against the normals", what));
  }
  CompactMesh(facets, positions, normals, result);
  result.flipped_faces = CountFlippedFaces(result.mesh, result.vertex_normals);
  return result;
}

nlohmann::json ReconstructionOptions::ToJson() const {
  return {{"smoothing_neighbors", smoothing_neighbors ? nlohmann::json(*smoothing_neighbors) : nlohmann::json(nullptr)},
          {"smooth", smooth},
          {"max_smoothing_radius_m", max_smoothing_radius_m},
          {"target_residual_noise_m", target_residual_noise_m},
          {"spacing_neighbors", spacing_neighbors},
          {"max_perimeter_spacings", max_perimeter_spacings},
          {"radius_ratio_bound", radius_ratio_bound},
          {"beta_rad", beta}};
}

}  // namespace glide
