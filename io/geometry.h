#pragma once
// glide's small geometry value types. Points are in the robot base frame unless a
// name says otherwise; all lengths in metres.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace glide {

/// Surface points with outward unit normals.
///   points   3 x N  positions [m]
///   normals  3 x N  outward unit normals, or 3 x 0 when the cloud has none
///   reliable N      1 where the normal estimate is trusted, 0 where not; empty = all trusted
/// An organized cloud (from a depth frame) has width * height == N, row-major pixels, and
/// NaN positions where the pixel had no reading; an unorganized cloud has height == 1.
struct SurfaceCloud {
  Eigen::Matrix3Xd points;
  Eigen::Matrix3Xd normals;
  std::vector<std::uint8_t> reliable;
  int width = 0;   // columns; equals N for an unorganized cloud
  int height = 1;  // rows; > 1 only for an organized cloud

  [[nodiscard]] Eigen::Index size() const { return points.cols(); }
  [[nodiscard]] bool has_normals() const { return normals.cols() == points.cols() && points.cols() > 0; }
  [[nodiscard]] bool organized() const { return height > 1; }
};

/// Triangle mesh.
///   vertices   3 x V  positions [m]
///   triangles  3 x F  vertex indices, counter-clockwise seen from outside (normal = outward)
struct TriangleMesh {
  Eigen::Matrix3Xd vertices;
  Eigen::Matrix3Xi triangles;
};

/// One taught-contact row: tool-centre position in the base frame and the force the
/// surface exerts on the tool (also base frame).
struct ContactSample {
  double t = 0.0;              // [s]
  Eigen::Vector3d p_base_tool;  // [m]
  Eigen::Vector3d f_surface;    // [N]
};

/// What the tool is doing at a trajectory sample (the CSV's `phase` column holds the number).
enum class TrajectoryPhase : std::uint8_t {
  kApproach = 0,  // from the start down to the surface (and, for a region, to its path's first point)
  kContact = 1,   // on the surface, polishing: a stroke, or a pass of a region's coverage path
  kTurn = 2,      // on the surface between two passes of a coverage path
  kRetract = 3,   // lifting off at the end
};

/// "approach", "contact", "turn", "retract".
const char* ToString(TrajectoryPhase phase);

/// One trajectory sample (the CSV `t,x,y,z,vx,vy,vz,nx,ny,nz,gamma,qw,qx,qy,qz,phase`).
struct TrajectorySample {
  double t = 0.0;                                    // [s]
  Eigen::Vector3d x = Eigen::Vector3d::Zero();       // position [m]
  Eigen::Vector3d v = Eigen::Vector3d::Zero();       // velocity [m/s]
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();      // outward normal (unit)
  double gamma = 0.0;                                // field value [m]
  // Desired tool orientation R_base_tool: tool z along -n, tool x along the motion's heading.
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  TrajectoryPhase phase = TrajectoryPhase::kApproach;
};

}  // namespace glide
