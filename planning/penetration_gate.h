#pragma once
// The non-penetration gate: before a trajectory is handed to control it is checked
// against a reference mesh (the CGAL reconstruction, or any mesh with outward winding)
// with Embree: every sample's signed distance (closest point within the tolerance band)
// and every segment between samples (ray casts: a segment that enters the material and
// leaves it through an opposite face has passed through a thin part, however short its
// samples make it look).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"
#include "surface/mesh_scene.h"

namespace glide {

struct GateOptions {
  double tolerance = 1e-3;      // [m]  deepest penetration accepted (sliding within a reconstruction's noise)
  double search_radius = 0.0;   // [m]  the band (beyond tool_radius) whose samples are queried; 0: 2 * tolerance
  double tool_radius = 0.0;     // [m]  samples are tool centres: clearance = signed distance - tool_radius
  double through_cosine = -0.5; // [-]  entry and exit faces with normals' cosine below this: passed through
};

enum class GateViolation : std::uint8_t {
  kNone = 0,
  kSampleTooDeep = 1,         // a sample (or a point inside a long segment) deeper than the tolerance
  kSegmentPassesThrough = 2,  // a segment enters the material and exits through an opposite face
};

/// What the gate found. Depths are positive into the material.
struct GateReport {
  bool penetration_free = true;
  GateViolation violation = GateViolation::kNone;  // the worst violation found
  /// Minimum over samples of (signed distance - tool_radius) [m]. Samples farther from the
  /// mesh than the band count with a lower bound of their distance, so a value of
  /// search_radius or more means "at least that far".
  double min_clearance_m = 0.0;
  int min_clearance_sample = -1;       // index of that sample
  double worst_depth_m = 0.0;          // deepest penetration found (0 if none) [m]
  int worst_sample = -1;               // sample (or segment start) where it is
  Eigen::Vector3d worst_point = Eigen::Vector3d::Zero();  // where it is [m]
  int samples = 0;
  int closest_queries = 0;             // closest-point queries made
  int rays = 0;                        // ray casts made
  double tolerance_m = 0.0;

  /// One line: the verdict, and the worst point when it failed.
  [[nodiscard]] std::string Describe() const;
};

/// Checks GateOptions. @throws InputError naming the first bad field.
void ValidateGateOptions(const GateOptions& options);

/// Runs the gate over `samples` (their positions x; in order). Single-threaded.
/// @throws InputError on bad options, an empty
/// trajectory or a non-finite position.
GateReport CheckPenetration(const MeshScene& scene, const std::vector<TrajectorySample>& samples,
                            const GateOptions& options = {});

/// @throws SafetyError with report.Describe() (prefixed by `what`) unless penetration_free.
void RequirePenetrationFree(const GateReport& report, const std::string& what = "trajectory");

}  // namespace glide
