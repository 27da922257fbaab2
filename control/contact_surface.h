#pragma once
// The environment the contact simulation presses on: a signed-distance and contact-normal
// query. Analytic plane and sphere for unit tests, and the true workpiece mesh through the
// Embree scene (surface/mesh_scene.h) for everything else.

#include <memory>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide {
class MeshScene;
}

namespace glide::control {

struct SurfaceQuery {
  bool found = false;                               // false: nothing within the search radius (free space)
  double signed_distance = 0.0;                     // [m], > 0 in free space, < 0 inside the workpiece
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // outward unit contact normal at the closest point
};

/// A workpiece surface seen from the tool point. Query is const, noexcept, allocation-free.
class ContactSurface {
 public:
  virtual ~ContactSurface() = default;
  [[nodiscard]] virtual SurfaceQuery Query(const Eigen::Vector3d& p_base) const noexcept = 0;
};

/// The half-space below the plane through `point` with outward normal `normal` (base frame).
class PlaneSurface final : public ContactSurface {
 public:
  /// @throws InputError if the normal is zero or anything is not finite.
  PlaneSurface(const Eigen::Vector3d& point, const Eigen::Vector3d& normal);
  [[nodiscard]] SurfaceQuery Query(const Eigen::Vector3d& p_base) const noexcept override;

 private:
  Eigen::Vector3d point_;
  Eigen::Vector3d normal_;
};

/// A solid ball (free space outside). @throws InputError on radius <= 0 or non-finite input.
class SphereSurface final : public ContactSurface {
 public:
  SphereSurface(const Eigen::Vector3d& center, double radius);
  [[nodiscard]] SurfaceQuery Query(const Eigen::Vector3d& p_base) const noexcept override;

 private:
  Eigen::Vector3d center_;
  double radius_;
};

/// The true surface as a triangle mesh, through the Embree scene's closest-point query.
/// The sign comes from the closest feature's pseudo-normal (outward by winding),
/// the contact normal is the direction from the closest point to the tool point. Points
/// farther than `search_radius` from the mesh are free space (MeshScene runs each query
/// under its own floating-point guard).
class MeshContactSurface final : public ContactSurface {
 public:
  /// Builds its own scene. @throws InputError on a bad mesh or search_radius <= 0.
  explicit MeshContactSurface(const TriangleMesh& mesh, double search_radius = 0.05);
  /// Uses `scene`, which must outlive this object.
  explicit MeshContactSurface(const MeshScene& scene, double search_radius = 0.05);
  ~MeshContactSurface() override;
  MeshContactSurface(const MeshContactSurface&) = delete;
  MeshContactSurface& operator=(const MeshContactSurface&) = delete;

  [[nodiscard]] SurfaceQuery Query(const Eigen::Vector3d& p_base) const noexcept override;

 private:
  std::unique_ptr<MeshScene> owned_;
  const MeshScene* scene_ = nullptr;
  double search_radius_ = 0.05;
};

}  // namespace glide::control
