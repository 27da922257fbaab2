#pragma once
// How well a program covered its region, measured on a reference mesh (the truth when there is
// one), not on the field (docs/metrics.md, "Coverage").
//
// The reference is sampled uniformly by area (about one point per `sample_spacing`^2, fixed
// seed) near the region. The region is defined on those samples the way the plan defines it
// on the field (planning/coverage.h), from the reference point nearest the plan's seed:
// disc R, the samples within geodesic distance R (Dijkstra over edges to the samples within
// 2.5 spacings); face, the samples whose normal lies within the face angle of the seed's;
// polygon, the samples the polygon contains; each only where the capture saw the surface
// (`seen`; connected through such samples): what was not seen was clipped from the plan's
// region (region.clipped_fraction) and is judged there, not here.
// Each contact sample c_k (a tool centre in contact, held for dt_k) is projected onto the
// reference, p_k. A region sample is covered when some p_k lies within the footprint radius W;
// its dwell density is sum_k dt_k [|p_k - x| <= W] / (pi W^2) [s/m^2].

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "planning/coverage.h"
#include "surface/mesh_scene.h"

namespace glide {

struct CoverageMetricsOptions {
  double footprint_radius = 0.005;  // [m] W
  double tool_radius = 0.0;         // [m] contact samples are tool centres this far above the surface
  double sample_spacing = 0.001;    // [m] of the reference's samples
  // whether the capture saw a reference point (the field's trusted space); unset: all seen
  std::function<bool(const Eigen::Vector3d&)> seen;
  // The planned tool centres whose distance to the reference is measured (3 x M; empty: the
  // contact samples'). A simulated tool in contact is pressed into the surface by F / k_e, so
  // the plan, not the simulated tool, is what must lie on the surface.
  Eigen::Matrix3Xd planned;
};

struct CoverageMetrics {
  double covered_fraction = 0.0;   // region samples within W of a contact sample's projection
  double outside_fraction = 0.0;   // contact samples whose projection lies outside the region
  double dwell_mean = 0.0;         // [s/m^2] mean dwell density over the region
  double dwell_cv = 0.0;           // its coefficient of variation (std / mean)
  double region_area_m2 = 0.0;     // [m^2] the region's area on the reference
  std::size_t contact_samples = 0;
  double max_abs_distance_m = 0.0;  // max |signed distance to the reference - tool_radius| of the planned samples
  double max_penetration_m = 0.0;   // max of -(signed distance - tool_radius), 0 if none below
  // The region's samples on the reference and their dwell densities (the report's heat map).
  Eigen::Matrix3Xd region_points;
  std::vector<double> dwell;
};

/// Measures the coverage of `region` (its spec and seed) by `contacts` (3 x K tool centres)
/// held for `dt` (K values [s]) on `reference`. @throws InputError on mismatched sizes, no
/// contact sample, non-finite values, or a reference with no surface near the region's seed.
CoverageMetrics MeasureCoverage(const MeshScene& reference, const SurfaceRegion& region,
                                const Eigen::Matrix3Xd& contacts, const std::vector<double>& dt,
                                const CoverageMetricsOptions& options);

}  // namespace glide
