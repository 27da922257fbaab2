#pragma once
// Region polishing: a region of the learned surface and a coverage path over it
// (docs/method.md, "Region polishing").
//
// The region is sampled on the level set Gamma = tool_radius by a geodesic flood from a seed:
// lattice steps of h in eight tangent directions, each projected back onto the level set by
// Newton steps along grad Gamma; a step landing within 0.6 h of a sample joins it. Geodesic
// distances are Dijkstra's over the samples with edges to every sample within 2.2 h (graph
// distances over such a radius graph exceed the true geodesic by about 1 %). Only trusted
// samples (FieldStatus::kOk, FieldSpace::kTrusted) belong to the region; the samples the
// region asks for that lie outside trusted space are counted as clipped.
//
// Region kinds:
//  - disc R:   the samples within geodesic distance R of the seed;
//  - face:     the connected trusted samples whose normal lies within face_angle_deg of the
//              seed's normal (the face the seed lies on; walls are another face), and for
//              which `contains` holds when it is set;
//  - polygon:  the connected samples for which `contains` holds (the app layer back-projects
//              them into the depth image and tests the user's polygon).
//
// The path lies on the same level set, a vertex every trace_step:
//  - raster: passes along direction d (the given raster direction, or the region's longest
//    axis: the principal axis of its samples in the seed's tangent plane), each the
//    intersection of the level set with a plane e . (x - seed) = o, e = n_seed x d the
//    stepover direction, traced by stepping along n x e and projecting back onto both the
//    plane and the level set; so a pass follows the surface around a cylinder or a dome.
//    The planes start min(W, S)/2 inside the region's extent along e and step by
//    S |P_n e|min (the smallest tangential part of e over the samples of the next band), so
//    the stepover measured on the surface stays at most S where the surface tilts away from
//    e. A pass ends min(W, S)/2 inside the region's border (the footprint reaches W beyond its
//    end, so the border is covered and the tool stays inside); a plane cutting the region in several
//    pieces gives several passes. Passes are joined boustrophedon-wise by turns.
//  - spiral (disc regions): an Archimedean spiral rho = S phi / (2 pi) about the seed, stepped
//    on the surface by the midpoint rule with heading c + (S / (2 pi rho)) r (r the unit radial
//    direction, the tangential part of x - seed; c = n x r), until the geodesic distance reaches
//    R - min(W, S)/2 - h/2, then one more turn at that distance (heading c) so the rim is covered;
//    stretches outside the region (or within min(W, S)/2 of its border) are left out and the
//    pieces joined by turns.
//  - a turn steps from one pass's end toward the next pass's start in the tangent plane,
//    projecting onto the level set, when that stays on trusted surface in the region; else it
//    follows the shortest chain of region samples between them (around a hole or a clipped part).

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "io/geometry.h"
#include "planning/lmds.h"
#include "surface/distance_field.h"

namespace glide {

/// The field as coverage planning queries it (any DistanceFieldLike through FieldQueryOf).
using FieldQuery = std::function<FieldSample(const Eigen::Vector3d&)>;

template <DistanceFieldLike Field>
FieldQuery FieldQueryOf(const Field& field) {
  return [&field](const Eigen::Vector3d& x) { return field.Evaluate(x); };
}

enum class RegionKind : std::uint8_t { kDisc = 0, kFace = 1, kPolygon = 2 };
enum class CoveragePattern : std::uint8_t { kRaster = 0, kSpiral = 1 };

/// "disc", "face", "polygon"; "raster", "spiral".
const char* ToString(RegionKind kind);
const char* ToString(CoveragePattern pattern);

struct RegionSpec {
  RegionKind kind = RegionKind::kDisc;
  double radius = 0.03;          // [m]   disc: geodesic radius
  double face_angle_deg = 35.0;  // [deg] face: normal within this of the seed's normal (the seen
                                 //       face of a default target, planning/run_points.h)
  // polygon: whether a point of the tool's level set (base frame) with normal n is inside the
  // polygon (required). face: optional, a further restriction to where the data saw the face
  // (glide run: within 3 mm of a point of the cloud's seen face), so the face ends where the
  // data's does and not where the field rounds the workpiece's edge off.
  std::function<bool(const Eigen::Vector3d& point, const Eigen::Vector3d& normal)> contains;
  std::string text;  // as the user wrote it ("disc:0.03", "face", "polygon:FILE"), for messages

  /// @throws InputError naming the bad field.
  void Validate() const;
};

/// Parses `disc:R`, `face` or `polygon:FILE` (the polygon's `contains` is left for the
/// caller, who has the camera). @throws InputError naming `what` and the forms expected.
RegionSpec ParseRegion(const std::string& text, const std::string& what);

struct CoverageOptions {
  double footprint_radius = 0.005;  // [m] W: the pad's contact radius
  double stepover = 0.0;            // [m] S: distance between passes (0: W)
  CoveragePattern pattern = CoveragePattern::kRaster;
  Eigen::Vector3d raster_dir = Eigen::Vector3d::Zero();  // passes along this (zero: the region's longest axis)
  double tool_radius = 0.0;         // [m] the path lies on Gamma = tool_radius
  double sample_spacing = 0.002;    // [m] h: the region's lattice step
  double trace_step = 0.001;        // [m] the path's vertex spacing
  int max_samples = 400000;         //     the region's lattice is refused beyond this

  [[nodiscard]] double EffectiveStepover() const { return stepover > 0.0 ? stepover : footprint_radius; }
  /// @throws InputError naming the bad field.
  void Validate() const;
  /// Every field, SI units in the key names.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// A region of the learned surface, sampled (see the file comment). Movable, not copyable.
class SurfaceRegion {
 public:
  SurfaceRegion(SurfaceRegion&&) noexcept;
  SurfaceRegion& operator=(SurfaceRegion&&) noexcept;
  ~SurfaceRegion();

  /// Every lattice sample, region or not: 3 x N on the level set [m], unit normals.
  [[nodiscard]] const Eigen::Matrix3Xd& points() const;
  [[nodiscard]] const Eigen::Matrix3Xd& normals() const;
  /// Geodesic distance of each sample from the seed [m].
  [[nodiscard]] const std::vector<double>& geodesic() const;
  /// 1 where the sample belongs to the region (trusted and inside).
  [[nodiscard]] const std::vector<std::uint8_t>& inside() const;
  [[nodiscard]] std::size_t inside_count() const;
  /// The share of the samples the region asked for that lie outside the trusted region.
  [[nodiscard]] double clipped_fraction() const;
  /// The seed on the level set, and its normal.
  [[nodiscard]] const Eigen::Vector3d& seed() const;
  [[nodiscard]] const Eigen::Vector3d& seed_normal() const;
  [[nodiscard]] double spacing() const;
  [[nodiscard]] const RegionSpec& spec() const;
  /// Largest geodesic distance of a region sample from the seed [m].
  [[nodiscard]] double max_geodesic() const;

  /// Whether the surface point x lies in the region: its nearest sample (within 1.2 h) is a
  /// region sample and, for a disc, min_j (geodesic_j + |x - x_j|) <= R over the samples near it.
  [[nodiscard]] bool Contains(const Eigen::Vector3d& x) const;
  /// Contains(x), and x at least `margin` inside the region's border (a disc: geodesic at most
  /// R - margin and the nearest sample at least margin - h from a clipped border; else the
  /// nearest sample's geodesic distance to the border at least margin).
  [[nodiscard]] bool ContainsWithin(const Eigen::Vector3d& x, double margin) const;
  /// The shortest chain of region samples (Dijkstra over edges within 2.2 h) from the one
  /// nearest a to the one nearest b, through samples at least `margin` inside the border (else,
  /// if there is no such chain, through any region samples); empty if none connects them.
  [[nodiscard]] std::vector<Eigen::Index> Route(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                                double margin = 0.0) const;
  /// min_j (geodesic_j + |x - x_j|) over the samples within 2.2 h of x; infinity if none.
  [[nodiscard]] double Geodesic(const Eigen::Vector3d& x) const;

  struct Impl;

 private:
  explicit SurfaceRegion(std::unique_ptr<Impl> impl);
  friend SurfaceRegion SampleRegion(const FieldQuery&, const Eigen::Vector3d&, const RegionSpec&,
                                    const CoverageOptions&);
  std::unique_ptr<Impl> impl_;
};

/// Samples `spec` on `field`'s level set Gamma = options.tool_radius from `seed` (projected
/// onto it first). @throws InputError when the seed does not project onto trusted surface,
/// the region has no trusted sample besides the seed, or it needs more than max_samples.
SurfaceRegion SampleRegion(const FieldQuery& field, const Eigen::Vector3d& seed, const RegionSpec& spec,
                           const CoverageOptions& options);

/// A coverage path: vertices on the level set, trace_step apart (less at a pass's end).
struct CoveragePath {
  std::vector<Eigen::Vector3d> points;
  std::vector<TrajectoryPhase> phases;  // per vertex: kContact (on a pass) or kTurn
  std::vector<double> arc_length;       // cumulative [m], arc_length[0] = 0
  int passes = 0;
  double pass_length_m = 0.0;           // total length of the passes [m]
  Eigen::Vector3d raster_dir = Eigen::Vector3d::Zero();  // raster: the passes' direction (unit)

  [[nodiscard]] double length() const { return arc_length.empty() ? 0.0 : arc_length.back(); }
};

/// The coverage path over `region` (see the file comment). @throws InputError when the
/// raster direction is parallel to the seed's normal, a spiral is asked for a region that is
/// not a disc, no pass could be traced, or a turn cannot be laid on trusted surface.
CoveragePath PlanCoveragePath(const FieldQuery& field, const SurfaceRegion& region, const CoverageOptions& options);

}  // namespace glide
