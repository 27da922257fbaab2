#include "control/contact_surface.h"

#include <cmath>

#include <fmt/format.h>

#include "io/error.h"

namespace glide::control {

PlaneSurface::PlaneSurface(const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  if (!point.allFinite() || !normal.allFinite() || normal.norm() < 1e-12) {
    throw InputError("PlaneSurface: the point and normal must be finite and the normal non-zero");
  }
  point_ = point;
  normal_ = normal.normalized();
}

SurfaceQuery PlaneSurface::Query(const Eigen::Vector3d& p_base) const noexcept {
  return {true, normal_.dot(p_base - point_), normal_};
}

SphereSurface::SphereSurface(const Eigen::Vector3d& center, double radius) : center_(center), radius_(radius) {
  if (!center.allFinite() || !std::isfinite(radius) || radius <= 0.0) {
    throw InputError(fmt::format("SphereSurface: the centre must be finite and the radius > 0, got {}", radius));
  }
}

SurfaceQuery SphereSurface::Query(const Eigen::Vector3d& p_base) const noexcept {
  const Eigen::Vector3d d = p_base - center_;
  const double r = d.norm();
  const Eigen::Vector3d normal = r > 1e-12 ? Eigen::Vector3d(d / r) : Eigen::Vector3d::UnitZ();
  return {true, r - radius_, normal};
}

}  // namespace glide::control
