#pragma once
// Independent surface model of the perceived points, for validating the learned field:
// CGAL jet smoothing, then CGAL Advancing Front surface reconstruction (which suits an
// open, single-sided patch seen from one view), every parameter derived from the points'
// average spacing. Faces are oriented to agree with the input's outward normals.

#include <optional>

#include <nlohmann/json.hpp>

#include "io/geometry.h"

namespace glide {

struct ReconstructionOptions {
  /// Jet-smoothing neighbours; unset: derived from the estimated noise and the density
  /// (enough neighbours to bring the noise down, capped so the neighbourhood stays
  /// within max_smoothing_radius_m).
  std::optional<int> smoothing_neighbors;
  bool smooth = true;                     // false: reconstruct the raw points
  double max_smoothing_radius_m = 0.012;  // [m] cap on the jet neighbourhood radius
  double target_residual_noise_m = 0.0004;  // [m] noise left after smoothing, aimed at
  int spacing_neighbors = 6;              // neighbours for compute_average_spacing
  /// Advancing Front: longest facet perimeter, in average spacings (longer facets are
  /// rejected, so holes and the patch's border are not bridged).
  double max_perimeter_spacings = 12.0;
  double radius_ratio_bound = 5.0;  // CGAL AFSR default
  double beta = 0.52;               // CGAL AFSR default [rad]

  /// Every field under its own name (`beta_rad`; smoothing_neighbors null when unset).
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// What the reconstruction did, with the mesh.
struct Reconstruction {
  TriangleMesh mesh;               // vertices are the (smoothed) input points that got a facet
  Eigen::Matrix3Xd vertex_normals;  // 3 x V: the input normal of each mesh vertex
  double average_spacing_m = 0.0;  // [m] of the input points (compute_average_spacing)
  double noise_estimate_m = 0.0;   // [m] robust RMS of local plane-fit residuals, before smoothing
  int smoothing_neighbors = 0;     // 0 when not smoothed
  int points_used = 0;             // finite, distinct points handed to AFSR
  int folded_faces_removed = 0;    // faces against the normals after orientation (fold-overs), dropped
  int flipped_faces = 0;           // faces of `mesh` disagreeing with the point normals (0 by construction)
};

/// Reconstructs a triangle mesh from surface points with outward normals (base frame).
/// NaN positions are skipped in organized clouds (pixels without a reading) and rejected
/// in unorganized ones.
/// @throws InputError naming `what` on an empty cloud, too few points (< 20), missing
/// normals, non-finite values, or points all on a line.
Reconstruction ReconstructSurface(const SurfaceCloud& cloud, const ReconstructionOptions& options = {},
                                  const char* what = "cloud");

/// Faces of `mesh` whose normal points against the mean outward normal of their three
/// vertices, where `vertex_normals` (3 x V) gives one normal per mesh vertex.
int CountFlippedFaces(const TriangleMesh& mesh, const Eigen::Matrix3Xd& vertex_normals);

}  // namespace glide
