#pragma once
// Analytic distance fields for the planner's tests: exact Gamma, gradient and normal, and
// an optional box as the trusted region. Each satisfies glide::DistanceFieldLike.

#include <cmath>
#include <optional>

#include <Eigen/Core>

#include "surface/distance_field.h"

namespace glide::test {

/// Axis-aligned box [lo, hi] standing in for the trusted region.
struct Box {
  Eigen::Vector3d lo;
  Eigen::Vector3d hi;
  [[nodiscard]] bool Contains(const Eigen::Vector3d& x) const noexcept {
    return (x.array() >= lo.array()).all() && (x.array() <= hi.array()).all();
  }
};

/// Gamma = |d| - radius, gradient d / |d|: the signed distance to the tube of `radius` around a
/// core (a point, a line, a circle), d being x minus its nearest core point; kWeakGradient on
/// the core, kOutsideTrustedRegion where not `trusted`.
inline FieldSample DistanceFromCore(const Eigen::Vector3d& d, double radius, bool trusted) noexcept {
  FieldSample s;
  const double r = d.norm();
  s.gamma = r - radius;
  if (r < 1e-12) {
    s.gradient.setZero();
    s.status = FieldStatus::kWeakGradient;
    return s;
  }
  s.gradient = d / r;
  s.normal = s.gradient;
  if (!trusted) s.status = FieldStatus::kOutsideTrustedRegion;
  return s;
}

/// Gamma = |x - center| - radius: the exact signed distance to a sphere.
struct SphereField {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.1;
  std::optional<Box> region;

  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
    return DistanceFromCore(x - center, radius, !region || region->Contains(x));
  }
};

/// Gamma = n . (x - point): the signed distance to a plane.
struct PlaneField {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit
  std::optional<Box> region;

  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
    FieldSample s;
    s.gamma = normal.dot(x - point);
    s.gradient = normal;
    s.normal = normal;
    if (region && !region->Contains(x)) s.status = FieldStatus::kOutsideTrustedRegion;
    return s;
  }
};

/// Gamma = z - z0 - A sin(kx x) cos(ky y): a wavy sheet (not a true distance: |grad| >= 1,
/// so Gamma / |grad Gamma| is the first-order signed distance).
struct WavyField {
  double z0 = 0.3;
  double amplitude = 0.01;  // [m]
  double kx = 20.0;         // [1/m]
  double ky = 15.0;         // [1/m]
  std::optional<Box> region;

  [[nodiscard]] double Height(double x, double y) const noexcept {
    return z0 + amplitude * std::sin(kx * x) * std::cos(ky * y);
  }
  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
    FieldSample s;
    s.gamma = x.z() - Height(x.x(), x.y());
    s.gradient = Eigen::Vector3d(-amplitude * kx * std::cos(kx * x.x()) * std::cos(ky * x.y()),
                                 amplitude * ky * std::sin(kx * x.x()) * std::sin(ky * x.y()), 1.0);
    s.normal = s.gradient.normalized();
    if (region && !region->Contains(x)) s.status = FieldStatus::kOutsideTrustedRegion;
    return s;
  }
};

/// Gamma = dist(x, axis line) - radius: an infinite cylinder about the line through `point`
/// along the unit `axis`.
struct CylinderField {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();  // unit
  double radius = 0.05;
  std::optional<Box> region;

  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
    const Eigen::Vector3d d = x - point;
    return DistanceFromCore(d - axis * axis.dot(d), radius, !region || region->Contains(x));
  }
};

/// Gamma = sqrt((rho - major)^2 + (z - z0)^2) - minor, rho = |(x, y) - (cx, cy)|: a torus
/// about the vertical line through `center`.
struct TorusField {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double major = 0.08;
  double minor = 0.03;
  std::optional<Box> region;

  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
    FieldSample s;
    const Eigen::Vector3d d = x - center;
    const double rho = std::hypot(d.x(), d.y());
    if (rho < 1e-12) {
      s.status = FieldStatus::kWeakGradient;
      return s;
    }
    const Eigen::Vector3d ring(center.x() + major * d.x() / rho, center.y() + major * d.y() / rho, center.z());
    return DistanceFromCore(x - ring, minor, !region || region->Contains(x));
  }
};

}  // namespace glide::test
