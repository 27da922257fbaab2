#pragma once
// A start x0 and a target x* chosen from the data when the user gives none (docs/method.md,
// "Default start and target"): the target on the learned surface well inside the face the
// data saw, the start above the surface at the paper's height, in space seen to be free.

#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "io/geometry.h"
#include "surface/distance_field.h"

namespace glide {

struct RunPointsOptions {
  double face_angle_deg = 35.0;   // [deg] face points: normal within this of the points' mean normal
  double min_inset_m = 0.01;      // [m] the target lies at least this far inside the seen face
  double height_m = 0.055;        // [m] the start's height above the surface (the paper's x0 - x*)
  double max_lateral_m = 0.14;    // [m] the start's largest lateral offset from the target (the paper's)
  double tool_radius_m = 0.0;     // [m] the tool's centre follows Gamma = tool_radius

  /// @throws InputError naming the option on a non-finite or out-of-range value.
  void Validate() const;
  /// Every field under its own name.
  [[nodiscard]] nlohmann::json ToJson() const;
};

struct RunPoints {
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  // x* on the level set Gamma = tool_radius [m]
  double target_inset_m = 0.0;   // [m] distance from x* to the nearest border of the seen face
  Eigen::Vector3d start = Eigen::Vector3d::Zero();   // x0 [m]
  double start_lateral_m = 0.0;  // [m] distance between the surface points below x0 and x*
};

/// The points of the seen face (below), 3 x F [m].
/// @throws InputError when the surface has too few usable points or no face.
Eigen::Matrix3Xd SeenFacePoints(const SurfaceCloud& surface, const RunPointsOptions& options);

/// The seen face: the points of `surface` (base frame, outward normals; unreliable points
/// left out) whose normal lies within face_angle_deg of their mean normal. Its border: face
/// points with a non-face point or a gap (no neighbour over a quarter turn around the normal,
/// within 3 median spacings) next to them. The target is the face point farthest from the
/// border (ties within 1 mm: the one nearest the face's centroid), projected onto the level
/// set along the field's normal; it must be trusted and at least min_inset_m inside.
/// @throws InputError when the face has no point that far inside (the message says how far
/// the best one is) or the projection fails.
RunPoints ChooseTarget(const DistanceField& field, const SurfaceCloud& surface, const RunPointsOptions& options);

/// Completes `points` with a start: height_m above the surface along the field's normal, at
/// the face point farthest from the target up to max_lateral_m (at least min_inset_m inside
/// the face, with the face under the whole chord to the target: no slide across a hole)
/// whose start lies in free space, else straight above the target.
/// @throws InputError when not even the point straight above the target is free space.
void ChooseStart(const DistanceField& field, const SurfaceCloud& surface, const RunPointsOptions& options,
                 RunPoints& points);

/// The trusted surface point nearest to `x`, on the tool's level set: the points of
/// `surface` nearest x in turn (at most 256) until one lies in trusted space and projects
/// onto Gamma = options.tool_radius_m there; nullopt when none does. What a refused start or
/// target suggests instead.
std::optional<Eigen::Vector3d> NearestTrustedSurfacePoint(const DistanceField& field, const SurfaceCloud& surface,
                                                          const Eigen::Vector3d& x, const RunPointsOptions& options);

/// A start `lift` [m] above `foot` along the field's normal there, when it lies in space the
/// capture saw (free or trusted), above the level set Gamma = tool_radius, with a usable
/// gradient at both; else nullopt.
std::optional<Eigen::Vector3d> StartAbove(const DistanceField& field, const Eigen::Vector3d& foot, double lift,
                                          double tool_radius);

}  // namespace glide
