#pragma once
// Embree 3 BVH over a triangle mesh: ray intersection and occlusion, closest point,
// unsigned and signed distance. Built once, then read-only: every query is const and safe
// to call from several threads at once. Every query runs Embree under ScopedFlushToZero
// (io/floating_point.h: FTZ/DAZ, as Embree asks) on the thread that calls Embree, and
// leaves that thread's floating-point mode as it found it.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"

namespace glide {

struct RayHit {
  double t = 0.0;                                    // ray parameter [m if dir is unit]
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // hit point
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit geometric normal of the triangle (mesh winding)
  int triangle = -1;
};

/// Which feature of the closest triangle the closest point lies on.
enum class MeshFeature : int {
  kNone = -1,
  kFace = 0,     // interior of the triangle
  kEdge = 1,     // on an edge (feature_index = 0: v0-v1, 1: v1-v2, 2: v2-v0)
  kVertex = 2,   // on a corner (feature_index = 0, 1, 2: v0, v1, v2)
};

struct ClosestPoint {
  bool found = false;                                // false when nothing lies within the search radius
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  double distance = 0.0;                             // unsigned [m]
  int triangle = -1;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit normal of the closest triangle
  MeshFeature feature = MeshFeature::kNone;
  int feature_index = -1;
  /// Angle-weighted pseudo-normal of the closest feature (face normal, edge normal = sum of
  /// the adjacent faces' normals, vertex normal = angle-weighted sum), unit. Its sign against
  /// (p - point) decides inside/outside correctly also when the closest feature is an edge
  /// or a vertex (Baerentzen & Aanaes 2005).
  Eigen::Vector3d pseudo_normal = Eigen::Vector3d::Zero();
};

class MeshScene {
 public:
  /// Validates the mesh (finite vertices, indices in range, at least one triangle) and
  /// builds the BVH. `what` names the mesh in error messages.
  /// @throws InputError on a bad mesh, Error if Embree fails.
  explicit MeshScene(const TriangleMesh& mesh, const std::string& what = "mesh");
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

  /// Batch of rays, 16 at a time (rtcIntersect16), split over threads (TBB).
  ///   origins, directions  3 x N;  out resized to N, nullopt where nothing was hit.
  /// @throws InputError if the sizes differ.
  void IntersectBatch(const Eigen::Matrix3Xd& origins, const Eigen::Matrix3Xd& directions,
                      std::vector<std::optional<RayHit>>& out, double t_near = 0.0, double t_far = 1e30) const;

  /// Closest point of the mesh within `max_radius` of p.
  [[nodiscard]] ClosestPoint Closest(const Eigen::Vector3d& p, double max_radius = 1e30) const noexcept;

  /// Batch closest points: points 3 x N; out resized to N. Split over threads (TBB).
  void ClosestBatch(const Eigen::Matrix3Xd& points, std::vector<ClosestPoint>& out,
                    double max_radius = 1e30) const;

  /// Signed distance: positive on the side the closest feature's pseudo-normal points to
  /// (outside, for outward winding). Returns NaN if nothing lies within max_radius.
  [[nodiscard]] double SignedDistance(const Eigen::Vector3d& p, double max_radius = 1e30) const noexcept;

  /// Batch signed distances: points 3 x N -> N values (NaN where nothing is within max_radius).
  [[nodiscard]] Eigen::VectorXd SignedDistanceBatch(const Eigen::Matrix3Xd& points, double max_radius = 1e30) const;

  [[nodiscard]] const TriangleMesh& mesh() const;
  /// Unit face normals by winding, 3 x F (zero for degenerate triangles).
  [[nodiscard]] const Eigen::Matrix3Xd& face_normals() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

namespace internal {

/// Exact closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection,
/// 5.1.5), with the feature it lies on. Written by hand: Embree gives no point-triangle
/// distance, and CGAL's would drag its kernel types into every query.
struct TrianglePoint {
  Eigen::Vector3d point;
  MeshFeature feature = MeshFeature::kFace;
  int feature_index = 0;
};
TrianglePoint ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                     const Eigen::Vector3d& c) noexcept;

}  // namespace internal
}  // namespace glide
