#pragma once
// Iso-surface extraction from a scalar function sampled on a regular grid, by marching
// tetrahedra. Written by hand: CGAL 5.5 has no isosurfacing package (it arrived in 6.0) and
// glide's other libraries have none either.

#include <functional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "io/geometry.h"

namespace glide {

/// Evaluates a scalar function at the columns of `points` (3 x M) into `values` (M). It is
/// called from several threads at once (on different points and values).
using BatchScalarFunction = std::function<void(const Eigen::Matrix3Xd& points, Eigen::VectorXd& values)>;

/// The level set {x : f(x) = iso} inside `box`, sampled every `step_m` (at most
/// `max_cells` grid cells; the step grows to fit). Each cube is cut into 6 tetrahedra
/// (Kuhn), so neighbouring cubes agree and the result is crack-free; vertices on shared grid
/// edges are welded. Triangles are wound so their normal points toward increasing f
/// (for Gamma: outward). Returns an empty mesh when f does not cross iso in the box.
/// @throws InputError on an empty box, step <= 0 or a non-finite step.
TriangleMesh ExtractLevelSet(const BatchScalarFunction& f, const Eigen::AlignedBox3d& box, double step_m,
                             double iso = 0.0, long long max_cells = 8'000'000);

}  // namespace glide
