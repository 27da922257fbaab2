#pragma once
// Analytic test surfaces for the distance-field tests: noisy samples with normals estimated
// from local plane fits (as perception would give them), and ground-truth probes near the
// surface whose signed distance is known exactly.

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "io/geometry.h"
#include "surface/distance_field.h"

namespace glide::test {

struct AnalyticShape {
  std::string name;
  double half_width = 0.15;  // [m] footprint: square |x|,|y| <= half_width, or disc for the cap
  bool disc = false;
  // Height z(x, y) and its gradient.
  double (*height)(double x, double y) = nullptr;
  Eigen::Vector2d (*slope)(double x, double y) = nullptr;

  [[nodiscard]] Eigen::Vector3d Point(double x, double y) const { return {x, y, height(x, y)}; }
  [[nodiscard]] Eigen::Vector3d Normal(double x, double y) const {
    const Eigen::Vector2d g = slope(x, y);
    return Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized();
  }
  [[nodiscard]] bool Inside(double x, double y) const {
    return disc ? x * x + y * y <= half_width * half_width : std::abs(x) <= half_width && std::abs(y) <= half_width;
  }
};

inline AnalyticShape PlaneShape() {
  AnalyticShape s;
  s.name = "plane";
  s.height = [](double x, double y) { return 0.30 + 0.1 * x - 0.05 * y; };
  s.slope = [](double, double) { return Eigen::Vector2d(0.1, -0.05); };
  return s;
}

// Sphere of radius 0.25 m, a cap 0.12 m in radius seen from above.
inline AnalyticShape SphereCapShape() {
  AnalyticShape s;
  s.name = "sphere_cap";
  s.half_width = 0.12;
  s.disc = true;
  s.height = [](double x, double y) { return 0.05 + std::sqrt(0.25 * 0.25 - x * x - y * y); };
  s.slope = [](double x, double y) {
    const double h = std::sqrt(0.25 * 0.25 - x * x - y * y);
    return Eigen::Vector2d(-x / h, -y / h);
  };
  return s;
}

// Wave: amplitude 1 cm, wavelength 12 cm along x (smallest radius of curvature 3.6 cm).
inline AnalyticShape WaveShape() {
  AnalyticShape s;
  s.name = "wave";
  s.height = [](double x, double) { return 0.30 + 0.01 * std::sin(2.0 * M_PI * x / 0.12); };
  s.slope = [](double x, double) {
    return Eigen::Vector2d(0.01 * 2.0 * M_PI / 0.12 * std::cos(2.0 * M_PI * x / 0.12), 0.0);
  };
  return s;
}

// An unorganized cloud of the points `p` with the normals `n`.
inline SurfaceCloud CloudFromPoints(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& n) {
  SurfaceCloud cloud;
  cloud.points.resize(3, static_cast<Eigen::Index>(p.size()));
  cloud.normals.resize(3, static_cast<Eigen::Index>(p.size()));
  for (std::size_t i = 0; i < p.size(); ++i) {
    cloud.points.col(static_cast<Eigen::Index>(i)) = p[i];
    cloud.normals.col(static_cast<Eigen::Index>(i)) = n[i];
  }
  cloud.width = static_cast<int>(p.size());
  cloud.height = 1;
  return cloud;
}

/// Jittered-grid samples (spacing [m]) with Gaussian noise along z (sigma [m]) and normals from
/// k = 15 nearest-neighbour plane fits, oriented to +z.
inline SurfaceCloud SampleShape(const AnalyticShape& shape, double spacing, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.3 * spacing, 0.3 * spacing);
  std::normal_distribution<double> gauss(0.0, noise);
  std::vector<Eigen::Vector3d> pts;
  for (double x = -shape.half_width; x <= shape.half_width; x += spacing) {
    for (double y = -shape.half_width; y <= shape.half_width; y += spacing) {
      const double u = x + jitter(rng), v = y + jitter(rng);
      if (!shape.Inside(u, v)) continue;
      Eigen::Vector3d p = shape.Point(u, v);
      p.z() += gauss(rng);
      pts.push_back(p);
    }
  }
  SurfaceCloud cloud;
  const auto n = static_cast<Eigen::Index>(pts.size());
  cloud.points.resize(3, n);
  for (Eigen::Index i = 0; i < n; ++i) cloud.points.col(i) = pts[static_cast<std::size_t>(i)];
  cloud.normals.resize(3, n);
  // Neighbours from a uniform grid of cells (the samples are a jittered grid).
  std::vector<std::pair<double, Eigen::Index>> d;
  for (Eigen::Index i = 0; i < n; ++i) {
    d.clear();
    for (Eigen::Index j = 0; j < n; ++j) {
      const Eigen::Vector2d dxy = cloud.points.col(j).head<2>() - cloud.points.col(i).head<2>();
      if (std::abs(dxy.x()) < 4 * spacing && std::abs(dxy.y()) < 4 * spacing) d.emplace_back(dxy.squaredNorm(), j);
    }
    const std::size_t k = std::min<std::size_t>(15, d.size());
    std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k), d.end());
    Eigen::Matrix3Xd local(3, static_cast<Eigen::Index>(k));
    for (std::size_t j = 0; j < k; ++j) local.col(static_cast<Eigen::Index>(j)) = cloud.points.col(d[j].second);
    const Eigen::Vector3d mean = local.rowwise().mean();
    const Eigen::Matrix3Xd c = local.colwise() - mean;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(c * c.transpose());
    Eigen::Vector3d nrm = eig.eigenvectors().col(0);
    if (nrm.z() < 0) nrm = -nrm;
    cloud.normals.col(i) = nrm;
  }
  cloud.width = static_cast<int>(n);
  return cloud;
}

/// Probes within 1 cm of the true surface: points s + t n, t uniform in [-1, 1] cm, whose
/// signed distance is t (exact for the plane and the sphere; for the wave as long as
/// |t| < its 3.6 cm radius of curvature). Returns 3 x M points, M distances, M true normals.
struct Probes {
  Eigen::Matrix3Xd x;
  Eigen::VectorXd distance;
  Eigen::Matrix3Xd normal;
};

inline Probes ProbeShape(const AnalyticShape& shape, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uv(-shape.half_width, shape.half_width);
  std::uniform_real_distribution<double> offset(-0.01, 0.01);
  Probes p;
  p.x.resize(3, count);
  p.distance.resize(count);
  p.normal.resize(3, count);
  for (int i = 0; i < count;) {
    const double u = uv(rng), v = uv(rng);
    if (!shape.Inside(u, v)) continue;
    const double t = offset(rng);
    const Eigen::Vector3d n = shape.Normal(u, v);
    p.x.col(i) = shape.Point(u, v) + t * n;
    p.distance[i] = t;
    p.normal.col(i) = n;
    ++i;
  }
  return p;
}

// Central differences (step h each way) of the field's double-precision reference Gamma at x.
inline Eigen::Vector3d ReferenceGradientByCentralDifferences(const DistanceField& field, const Eigen::Vector3d& x,
                                                             double h) {
  Eigen::Vector3d numeric;
  for (int c = 0; c < 3; ++c) {
    Eigen::Vector3d e = Eigen::Vector3d::Zero();
    e[c] = h;
    numeric[c] = (field.EvaluateReference(x + e).gamma - field.EvaluateReference(x - e).gamma) / (2 * h);
  }
  return numeric;
}

}  // namespace glide::test
