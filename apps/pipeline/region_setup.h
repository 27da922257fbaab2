#pragma once
// The regions `glide plan` and `glide run` take (--region KIND:ARG), resolved against the
// capture: a polygon is drawn in the capture's depth-image pixels, so its test back-projects a
// surface point through the capture's camera (camera.json, extrinsics.json).

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "planning/coverage.h"
#include "io/geometry.h"
#include "planning/coverage_metrics.h"
#include "surface/distance_field.h"

namespace glide {

/// Reads a polygon CSV: header `u,v`, at least three vertices [px], finite.
/// @throws InputError naming the file.
std::vector<Eigen::Vector2d> ReadPolygonCsv(const std::filesystem::path& path);

/// Even-odd point-in-polygon test in the image plane.
bool PolygonContains(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& uv);

/// Parses `--region` (`what` names the option in errors). A polygon reads its CSV and the
/// camera of `capture` (required for it): a point x on the tool's level set with normal n is
/// inside when its surface point x - tool_radius n projects into the polygon and faces the camera.
/// @throws InputError on a bad region, a polygon without a capture, or a capture without
/// extrinsics.json.
RegionSpec ResolveRegion(const std::string& text, const std::string& what,
                         const std::optional<std::filesystem::path>& capture, double tool_radius);

/// Restricts a face region to where the data saw the face: a point x of the level set (normal
/// n) counts when a point of `face_points` lies within 3 mm of x - tool_radius n.
void RestrictToSeenFace(RegionSpec& spec, Eigen::Matrix3Xd face_points, double tool_radius);

/// A region sampled on the field and its coverage path.
struct RegionProgram {
  SurfaceRegion region;
  CoveragePath path;
};

/// Samples `spec` around `seed` on `field` and lays the coverage path; warns (spdlog) when
/// the region was clipped to the trusted surface, saying how much. @throws InputError as
/// SampleRegion and PlanCoveragePath do.
RegionProgram PlanRegion(const DistanceField& field, const Eigen::Vector3d& seed, const RegionSpec& spec,
                         const CoverageOptions& coverage);

/// The planned samples in contact (phases contact and turn), 3 x M.
Eigen::Matrix3Xd PlannedContacts(const std::vector<TrajectorySample>& samples);

/// The region and path as run.json / TRAJ.json record them.
nlohmann::json RegionJson(const RegionProgram& program, const CoverageOptions& coverage);

/// The coverage metrics as run.json / TRAJ.json record them (without the heat map's samples).
nlohmann::json CoverageJson(const CoverageMetrics& metrics);

}  // namespace glide
