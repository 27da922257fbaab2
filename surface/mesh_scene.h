#pragma once
// Embree 3 BVH over a triangle mesh: ray intersection and occlusion, closest point,
// unsigned and signed distance. Built once, then read-only: every query is const and safe
// to call from several threads at once. Threads that query should call
// EnableFlushToZero() once (Embree asks for FTZ/DAZ in MXCSR, which is per thread).

#include <memory>
#include <optional>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide {

/// Sets flush-to-zero and denormals-are-zero on the calling thread, as Embree asks.
void EnableFlushToZero() noexcept;

struct RayHit {
  double t = 0.0;                                    // ray parameter [m if dir is unit]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // hit point
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit geometric normal of the triangle (mesh winding)
  int triangle = -1;
};

struct ClosestPoint {
  bool found = false;                                // false when nothing lies within the search radius
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  double distance = 0.0;                             // unsigned [m]
  int triangle = -1;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit normal of the closest triangle
};

class MeshScene {
 public:
  /// Validates the mesh (ValidateMesh) and builds the BVH. @throws InputError / Error.
  explicit MeshScene(const TriangleMesh& mesh);
  ~MeshScene();
  MeshScene(MeshScene&&) noexcept;
  MeshScene& operator=(MeshScene&&) noexcept;
  MeshScene(const MeshScene&) = delete;
  MeshScene& operator=(const MeshScene&) = delete;

  /// First hit along origin + t * direction, t in [t_near, t_far].
  [[nodiscard]] std::optional<RayHit> Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                                                double t_near = 0.0, double t_far = 1e30) const noexcept;
  /// True if anything is hit in [t_near, t_far].
  [[nodiscard]] bool Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                              double t_near = 0.0, double t_far = 1e30) const noexcept;

  /// Closest point of the mesh within `max_radius` of p.
  [[nodiscard]] ClosestPoint Closest(const Eigen::Vector3d& p, double max_radius = 1e30) const noexcept;

  /// Signed distance: positive on the side the closest triangle's normal points to.
  /// Returns NaN if nothing lies within max_radius.
  [[nodiscard]] double SignedDistance(const Eigen::Vector3d& p, double max_radius = 1e30) const noexcept;

  [[nodiscard]] const TriangleMesh& mesh() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace glide
