#pragma once
// The fine level of the auto preset (docs/method.md section 1, "Multi-scale field"): a
// narrow-kernel level fitted to the coarse field's residual in the band around creases,
// kept when held-out validation says it helps.

#include <optional>
#include <vector>

#include "surface/distance_field.h"
#include "surface/field_search.h"
#include "surface/fit_options.h"
#include "surface/svm_adapter.h"
#include "surface/training_set.h"

namespace glide::internal {

struct FineChoice {
  bool chosen = false;
  std::optional<DistanceField> field;  // chosen: the coarse levels and the fine one
  SvrParameters params;                // chosen: the fine level's
  double work = 0.0;                   // of every fine fit tried
  Eigen::Index crease_points = 0;      // chosen: surface points of its crease band
};

/// For each training surface point of `set` (its columns of set.surface_normals), the distance
/// to the nearest training surface point whose normal is more than 45 deg from its own, where
/// that distance is below `reach` [m]; infinity otherwise.
std::vector<double> CreaseDistances(const TrainingSet& set, double reach);

/// The fine sigmas to try: options.fine_sigma, or the coarse sigma times 1/2, 1/3 and 1/5,
/// those not narrower than the subsample's spacing (the voxel edge, at least the cloud's
/// spacing): between samples a narrower kernel has nothing to fit.
std::vector<double> FineSigmas(const TrainingSet& set, double coarse_sigma, const CloudScale& scale,
                               const FitOptions& options);

/// Fits the fine level to the coarse field's residual on the near-surface samples of `set`
/// (the shell left out) of the points within 1.5 fine sigmas of a crease; every other near
/// sample gets the target 0, inside the tube, so the level adds no support vector there and
/// cannot fit the noise of the smooth parts. Tries each of FineSigmas while the work `left`
/// [work units] covers the costliest fine fit so far (the first while anything is left),
/// scores each two-level field on the held-out points (ValidationScore) and keeps the best if
/// it beats the coarse field alone by kScoreMargin (always, when options.fine_sigma is set).
/// Appends every fit tried to `candidates`.
FineChoice FineLevel(const DistanceField& coarse, const TrainingSet& set, double coarse_sigma, const CloudScale& scale,
                     const FitOptions& options, double left, std::vector<FitCandidate>& candidates);

}  // namespace glide::internal
