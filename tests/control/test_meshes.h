#pragma once
// Small analytic meshes for the control tests.

#include <cmath>

#include "io/geometry.h"

namespace glide::control::test {

/// A spherical cap of radius `radius` centred at `center`, polar angle up to `max_angle`
/// around +z, outward winding. rings x segments quads.
inline TriangleMesh DomeMesh(const Eigen::Vector3d& center, double radius, double max_angle, int rings = 60,
                             int segments = 160) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, 1 + rings * segments);
  mesh.vertices.col(0) = center + radius * Eigen::Vector3d::UnitZ();
  for (int r = 1; r <= rings; ++r) {
    const double polar = max_angle * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double azimuth = 2.0 * M_PI * s / segments;
      mesh.vertices.col(1 + (r - 1) * segments + s) =
          center + radius * Eigen::Vector3d(std::sin(polar) * std::cos(azimuth), std::sin(polar) * std::sin(azimuth),
                                            std::cos(polar));
    }
  }
  const int faces = segments + 2 * segments * (rings - 1);
  mesh.triangles.resize(3, faces);
  int f = 0;
  auto vertex = [&](int ring, int s) { return 1 + (ring - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) mesh.triangles.col(f++) = Eigen::Vector3i(0, vertex(1, s), vertex(1, s + 1));
  for (int r = 1; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = vertex(r, s), b = vertex(r, s + 1), c = vertex(r + 1, s), d = vertex(r + 1, s + 1);
      mesh.triangles.col(f++) = Eigen::Vector3i(a, c, d);
      mesh.triangles.col(f++) = Eigen::Vector3i(a, d, b);
    }
  }
  return mesh;
}

}  // namespace glide::control::test
