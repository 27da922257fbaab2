#pragma once
// How well a learned distance field Gamma matches an independent reference surface (a
// reconstruction of the same points, or a synthetic capture's truth.ply), in both
// directions. docs/metrics.md defines every number and its pass/fail threshold.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "io/geometry.h"
#include "surface/distance_field.h"
#include "surface/mesh_scene.h"

namespace glide {

/// Summary of a set of signed errors or distances.
struct ErrorSummary {
  Eigen::Index count = 0;
  double mean = 0.0;     // signed mean
  double rms = 0.0;
  double p95_abs = 0.0;  // 95th percentile of |value|
  double max_abs = 0.0;
};

/// Summarises `values` (NaN when empty).
ErrorSummary Summarize(const std::vector<double>& values);

/// Which part of the reference the metrics judge.
enum class MeasuredPart : std::uint8_t {
  kSeen = 0,    // what the capture saw: in the field's trusted space and, for a depth capture, visible
                // from its camera (the first hit of the camera's ray on the reference); the zero set
                // clipped to the trusted space
  kUnseen = 1,  // the rest of the reference in the box (informational: how the field extrapolates);
                // no zero-set metrics
};

struct FieldMetricsOptions {
  MeasuredPart part = MeasuredPart::kSeen;
  double band_m = 0.005;              // [m] band half-width around the reference for Gamma vs signed distance
  int surface_samples = 20000;        // area-uniform samples on each mesh
  double coverage_tolerance_m = 0.001;  // [m] "covered" = within this of the zero set
  double grid_step_m = 0.0;           // [m] marching-tetrahedra step; 0: 1/120 of the box's largest side, >= 0.5 mm
  double visibility_tolerance_m = 0.002;  // [m] a camera ray may meet the reference this short of a sample
  // Normals are compared where the reference is smooth: no reference normal within
  // smooth_radius_m of the sample (along the surface samples) is more than smooth_max_deg from
  // the sample's own. A reconstruction rounds creases into bands of high curvature; there its
  // normal is no judge of the field's.
  double smooth_radius_m = 0.004;     // [m]
  double smooth_max_deg = 15.0;       // [deg]
  std::uint64_t seed = 1;

  /// Every field under its own name (`part`: "seen" or "unseen").
  [[nodiscard]] nlohmann::json ToJson() const;
};

struct FieldMetrics {
  ErrorSummary gamma_at_vertices;  // Gamma at the reference's vertices inside the box [m]
  ErrorSummary band;               // Gamma - signed distance to the reference, |sd| <= band [m]
  ErrorSummary normal_deg;         // angle(grad Gamma, reference normal) where the reference is smooth [deg]
  ErrorSummary zero_to_reference;  // zero-set samples -> reference, unsigned [m] (beyond the reference's border excluded)
  ErrorSummary reference_to_zero;  // reference samples -> zero set, unsigned [m] (beyond the zero set's border excluded)
  double hausdorff_m = 0.0;        // max of both directions' max; NaN when the zero set is empty
  double mean_distance_m = 0.0;    // mean over both directions' samples; NaN when the zero set is empty
  double coverage = 0.0;           // fraction of the measured reference samples within coverage_tolerance_m of the
                                   // (clipped) zero set; NaN without a measured sample
  MeasuredPart part = MeasuredPart::kSeen;
  bool observed = false;             // the field records what it observed (else the whole box is measured)
  Eigen::Index samples_in_box = 0;   // reference samples in the box
  Eigen::Index measured_samples = 0;  // of them, in the measured part
  Eigen::Index smooth_samples = 0;   // of those, where the reference is smooth (the normal metric's)
  double zero_set_area_m2 = 0.0;     // area of the zero set in the box [m^2]
  double untrusted_zero_set_area_m2 = 0.0;  // of it, outside the trusted space (clipped away) [m^2]
  double coverage_tolerance_m = 0.001;
  double grid_step_m = 0.0;        // [m] actually used
  Eigen::AlignedBox3d box;         // where everything was measured
  Eigen::Index reference_triangles = 0;

  // Raw values for plots.
  TriangleMesh zero_set;                  // Gamma = 0 inside the box, clipped to the trusted space
  Eigen::VectorXd zero_set_vertex_error;  // signed distance of each zero-set vertex to the reference [m]
  std::vector<double> vertex_gamma;       // Gamma at each reference vertex in the box [m]
  std::vector<double> band_error;         // Gamma - sd [m]
  std::vector<double> normal_angle_deg;   // [deg]
};

/// The box the metrics look at: the cloud's bounding box grown by `margin_m`. Checks that
/// the cloud is non-empty and that it lies in the field's frame: at least half of its
/// finite points must be in the field's trusted region (or, without one, within 3 sigma
/// of a support vector's bounding box).
/// @throws InputError naming `what_cloud` / `what_field` on an empty cloud or no overlap.
Eigen::AlignedBox3d MetricsBox(const SurfaceCloud& cloud, const DistanceField& field, double margin_m,
                               const char* what_cloud = "cloud", const char* what_field = "model");

/// Every metric of `field` against the part of `reference` inside `box` that options.part
/// names (docs/metrics.md). A field without an observed space has everything in the box seen.
/// Statistics over no sample are NaN.
/// @throws InputError if the field is empty or the reference has no vertex in the box
/// (`what_reference` names it).
/// `zero_set`, when given, is MetricsZeroSet(field, box, options): several references of one
/// field then share one extraction, with the same metrics.
FieldMetrics ComputeFieldMetrics(const DistanceField& field, const MeshScene& reference, const Eigen::AlignedBox3d& box,
                                 const FieldMetricsOptions& options = {}, const char* what_reference = "reference",
                                 const TriangleMesh* zero_set = nullptr);

/// The zero set ComputeFieldMetrics measures: ExtractZeroSet over `box` at the metrics' grid
/// step (options.grid_step_m, or box's largest side / 120, at least 0.5 mm).
TriangleMesh MetricsZeroSet(const DistanceField& field, const Eigen::AlignedBox3d& box,
                            const FieldMetricsOptions& options);

/// Zero level set of `field` inside `box` (marching tetrahedra, surface/level_set.h).
TriangleMesh ExtractZeroSet(const DistanceField& field, const Eigen::AlignedBox3d& box, double step_m);

}  // namespace glide
