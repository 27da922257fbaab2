#pragma once
// Held-out validation of a fitted distance field: probes along the outward normals of surface
// points the fit never trained on, and the score the parameter search minimises.

#include <Eigen/Core>

#include "surface/distance_field.h"
#include "surface/training_set.h"

namespace glide {

/// Errors of a field on held-out surface points p (normal n): probes p + t n, t in
/// {-1, -0.5, 0, 0.5, 1} cm, compared with t; normals compared at p.
struct ValidationError {
  double rms_m = 0.0;
  double max_abs_m = 0.0;
  double normal_p95_deg = 0.0;
  double normal_rms_deg = 0.0;    // root mean square of the normal angle
  double trusted_fraction = 0.0;  // of the probes, status kOk
  Eigen::Index probes = 0;
};

/// The validation score auto minimises: mean squared distance error over (1 mm)^2 plus mean
/// squared normal angle over (5 deg)^2, each error in units of the fit's accuracy target.
/// Mean squares, not percentiles: noise in the held-out points and normals adds the same
/// constant to every candidate's mean square, so it does not change their order.
double ValidationScore(const ValidationError& v);

/// Validation errors of `field` on the held-out points of `set` (set.validation_points and
/// set.validation_normals), with the floating-point mode of a fit.
ValidationError Validate(const DistanceField& field, const TrainingSet& set);

namespace internal {
/// Validate with the probes outside and on the surface only, t in {0, 0.5, 1} cm: a probe
/// p + t n with t > 0 off a convex body is exactly t from it, while inside (t < 0) near a
/// convex crease the other piece is nearer than |t|.
ValidationError ValidateOutside(const DistanceField& field, const TrainingSet& set);
}  // namespace internal

}  // namespace glide
