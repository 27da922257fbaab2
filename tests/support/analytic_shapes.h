#pragma once
// Analytic workpieces nothing in glide was tuned on, as triangle meshes with their solids'
// signed distances: a sphere cap, a capped cylinder lying along x, the upper half of a torus.
// Each mesh's mean normal points up, so `glide synth --mesh` only translates it.

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide::test {

using SignedDistance = std::function<double(const Eigen::Vector3d&)>;
using Normal = std::function<Eigen::Vector3d(const Eigen::Vector3d&)>;

// A shape in its own frame: the surface as a parametric grid and its solid's signed distance.
struct Shape {
  std::string name;
  std::function<Eigen::Vector3d(double, double)> surface;  // (u, v) in [0, 1]^2
  int nu = 120, nv = 120;
  SignedDistance sd;  // of the solid, outward positive
};

// The gradient of `sd` by central differences (unit): the analytic normal.
inline Eigen::Vector3d GradientOf(const SignedDistance& sd, const Eigen::Vector3d& p) {
  const double h = 1e-5;
  Eigen::Vector3d g;
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[c] = h;
    g[c] = (sd(p + e) - sd(p - e)) / (2.0 * h);
  }
  return g.normalized();
}

// The grid's triangles, each wound so its normal points along the solid's outward gradient.
inline TriangleMesh Triangulate(const Shape& s) {
  TriangleMesh mesh;
  mesh.vertices.resize(3, (s.nu + 1) * (s.nv + 1));
  for (int i = 0; i <= s.nu; ++i) {
    for (int j = 0; j <= s.nv; ++j) mesh.vertices.col(i * (s.nv + 1) + j) = s.surface(double(i) / s.nu, double(j) / s.nv);
  }
  std::vector<Eigen::Vector3i> faces;
  const auto add = [&](int a, int b, int c) {
    const Eigen::Vector3d pa = mesh.vertices.col(a), pb = mesh.vertices.col(b), pc = mesh.vertices.col(c);
    const Eigen::Vector3d n = (pb - pa).cross(pc - pa);
    if (n.norm() < 1e-12) return;  // degenerate at a pole
    faces.push_back(n.dot(GradientOf(s.sd, (pa + pb + pc) / 3.0)) >= 0.0 ? Eigen::Vector3i(a, b, c)
                                                                         : Eigen::Vector3i(a, c, b));
  };
  for (int i = 0; i < s.nu; ++i) {
    for (int j = 0; j < s.nv; ++j) {
      const int a = i * (s.nv + 1) + j, b = a + s.nv + 1;
      add(a, b, b + 1);
      add(a, b + 1, a + 1);
    }
  }
  mesh.triangles.resize(3, static_cast<Eigen::Index>(faces.size()));
  for (std::size_t f = 0; f < faces.size(); ++f) mesh.triangles.col(static_cast<Eigen::Index>(f)) = faces[f];
  return mesh;
}

inline Shape SphereCap() {
  const double R = 0.09, h = 0.045;
  const double polar = std::acos((R - h) / R);
  Shape s;
  s.name = "sphere_cap";
  s.surface = [=](double u, double v) {
    const double theta = u * polar, phi = v * 2.0 * M_PI;
    return Eigen::Vector3d(R * std::sin(theta) * std::cos(phi), R * std::sin(theta) * std::sin(phi),
                           R * std::cos(theta) - (R - h));
  };
  s.sd = [=](const Eigen::Vector3d& p) { return (p - Eigen::Vector3d(0, 0, -(R - h))).norm() - R; };
  return s;
}

// A cylinder of radius r lying along x (length L), its upper half and its two half-disc ends,
// as one grid: u runs cap, side, cap.
inline Shape LyingCylinder() {
  const double r = 0.04, L = 0.16;
  Shape s;
  s.name = "lying_cylinder";
  s.nu = 160;
  s.nv = 90;
  s.surface = [=](double u, double v) {
    const double phi = v * M_PI;  // 0 .. pi over the top
    const double cap = 0.2;       // share of u for each end cap
    double x, rho;
    if (u < cap) {
      x = -0.5 * L, rho = r * u / cap;
    } else if (u > 1.0 - cap) {
      x = 0.5 * L, rho = r * (1.0 - u) / cap;
    } else {
      x = -0.5 * L + L * (u - cap) / (1.0 - 2.0 * cap), rho = r;
    }
    return Eigen::Vector3d(x, rho * std::cos(phi), rho * std::sin(phi));
  };
  s.sd = [=](const Eigen::Vector3d& p) {
    const Eigen::Vector2d d(std::hypot(p.y(), p.z()) - r, std::abs(p.x()) - 0.5 * L);
    return std::min(std::max(d.x(), d.y()), 0.0) + d.cwiseMax(0.0).norm();
  };
  return s;
}

inline Shape TorusTop() {
  const double R = 0.06, r = 0.025;
  Shape s;
  s.name = "torus_top";
  s.nu = 180;
  s.nv = 60;
  s.surface = [=](double u, double v) {
    const double phi = u * 2.0 * M_PI, theta = v * M_PI;  // theta 0 .. pi: outer equator, top, inner equator
    return Eigen::Vector3d((R + r * std::cos(theta)) * std::cos(phi), (R + r * std::cos(theta)) * std::sin(phi),
                           r * std::sin(theta));
  };
  s.sd = [=](const Eigen::Vector3d& p) { return std::hypot(std::hypot(p.x(), p.y()) - R, p.z()) - r; };
  return s;
}

}  // namespace glide::test
