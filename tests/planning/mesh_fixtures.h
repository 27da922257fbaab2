#pragma once
// Small meshes for the gate's tests and benchmarks, with outward (counter-clockwise seen
// from outside) winding.

#include <cmath>
#include <functional>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide::test {

/// The height field z = height(x, y) over [x0, x1] x [y0, y1] on an nx x ny vertex grid,
/// normals up (+z). 2 (nx - 1)(ny - 1) triangles.
inline TriangleMesh HeightFieldMesh(const std::function<double(double, double)>& height, double x0, double x1,
                                    double y0, double y1, int nx, int ny) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, static_cast<Eigen::Index>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = x0 + (x1 - x0) * i / (nx - 1);
      const double y = y0 + (y1 - y0) * j / (ny - 1);
      mesh.vertices.col(static_cast<Eigen::Index>(j) * nx + i) = Eigen::Vector3d(x, y, height(x, y));
    }
  }
  mesh.triangles.resize(3, 2 * static_cast<Eigen::Index>(nx - 1) * (ny - 1));
  Eigen::Index t = 0;
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int v00 = j * nx + i, v10 = v00 + 1, v01 = v00 + nx, v11 = v01 + 1;
      mesh.triangles.col(t++) = Eigen::Vector3i(v00, v10, v11);
      mesh.triangles.col(t++) = Eigen::Vector3i(v00, v11, v01);
    }
  }
  return mesh;
}

/// The closed box [lo, hi], 12 triangles, normals outward.
inline TriangleMesh BoxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, 8);
  for (int k = 0; k < 8; ++k) {
    mesh.vertices.col(k) = Eigen::Vector3d((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                           (k & 4) ? hi.z() : lo.z());
  }
  // Faces as quads (a, b, c, d) counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  mesh.triangles.resize(3, 12);
  for (int f = 0; f < 6; ++f) {
    mesh.triangles.col(2 * f) = Eigen::Vector3i(quads[f][0], quads[f][1], quads[f][2]);
    mesh.triangles.col(2 * f + 1) = Eigen::Vector3i(quads[f][0], quads[f][2], quads[f][3]);
  }
  return mesh;
}

}  // namespace glide::test
