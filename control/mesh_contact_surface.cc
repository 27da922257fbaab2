// The mesh-backed ContactSurface, in its own file so that code using only the analytic
// surfaces does not pull in the Embree scene.

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "control/contact_surface.h"
#include "io/error.h"
#include "surface/mesh_scene.h"

namespace glide::control {

namespace {

double CheckedRadius(double search_radius) {
  if (!std::isfinite(search_radius) || search_radius <= 0.0) {
    throw InputError(fmt::format("MeshContactSurface: search radius = {} m must be > 0", search_radius));
  }
  return search_radius;
}

}  // namespace

MeshContactSurface::MeshContactSurface(const TriangleMesh& mesh, double search_radius)
    : owned_(std::make_unique<MeshScene>(mesh)), scene_(owned_.get()), search_radius_(CheckedRadius(search_radius)) {}

MeshContactSurface::MeshContactSurface(const MeshScene& scene, double search_radius)
    : scene_(&scene), search_radius_(CheckedRadius(search_radius)) {}

MeshContactSurface::~MeshContactSurface() = default;

SurfaceQuery MeshContactSurface::Query(const Eigen::Vector3d& p_base) const noexcept {
  const ClosestPoint closest = scene_->Closest(p_base, search_radius_);
  if (!closest.found) return {false, std::numeric_limits<double>::infinity(), Eigen::Vector3d::UnitZ()};
  const Eigen::Vector3d d = p_base - closest.point;
  // The angle-weighted pseudo-normal decides the side correctly also at edges and corners.
  const double side = d.dot(closest.pseudo_normal) >= 0.0 ? 1.0 : -1.0;
  SurfaceQuery query;
  query.found = true;
  query.signed_distance = side * closest.distance;
  // The contact normal of a ball (or point) on a mesh is along p - q; on the surface, or
  // numerically so, the triangle's own normal.
  query.normal = closest.distance > 1e-9 ? Eigen::Vector3d(side * d / closest.distance) : closest.normal;
  return query;
}

}  // namespace glide::control
