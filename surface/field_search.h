#pragma once
// The hyper-parameter search of the auto preset (docs/method.md section 1): a coordinate
// search over a grid of kernel widths, multiples of the data's C and epsilon, and offsets;
// each candidate fitted on a subsample and scored on its held-out points, all within a
// deterministic work budget (libsvm solver iterations x training samples).

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <vector>

#include "io/geometry.h"
#include "surface/field_validation.h"
#include "surface/fit_options.h"
#include "surface/svm_adapter.h"
#include "surface/training_set.h"

namespace glide {

/// One fit tried by auto: a search candidate or a fine level.
struct FitCandidate {
  int level = 0;  // 0: the coarse search (on a subsample); 1: a fine level (on the final set)
  SvrParameters params;
  std::vector<double> offsets;
  Eigen::Index surface_points = 0;  // level 1: the surface points of the crease band
  Eigen::Index training_samples = 0;
  Eigen::Index support_vectors = 0;  // of this level
  double fit_time_s = 0.0;
  long long iterations = 0;  // libsvm solver iterations
  double work = 0.0;         // iterations x training samples (the budget's unit)
  double score = 0.0;        // validation score (lower is better; see ValidationScore)
  ValidationError validation;
};

namespace internal {

// A candidate must beat the best so far by this fraction of its score: the candidates are
// scored on the same held-out points, and smaller differences would pick costlier models
// (higher C, narrower tube) for nothing.
inline constexpr double kScoreMargin = 0.02;
inline constexpr double kMinEpsilon = 1e-4;  // [m] auto's tube never narrower (fit time, no gain)

/// A budget of libsvm work [iterations x training samples] and what has been spent of it.
struct WorkBudget {
  double total = 0.0;
  double spent = 0.0;

  /// The budget of `seconds` nominal seconds at kReferenceWorkPerSecond.
  static WorkBudget FromSeconds(double seconds) { return {seconds * kReferenceWorkPerSecond, 0.0}; }
  [[nodiscard]] double Left() const { return total - spent; }
};

/// Cherkassky & Ma, "Practical selection of SVM parameters and noise estimation for SVM
/// regression" (Neural Networks 17, 2004): C from the spread of the labels y,
/// C = max(|mean + 3 std|, |mean - 3 std|).
double LabelScaleC(const Eigen::VectorXd& y);
/// The same paper's epsilon from the noise [m] and the sample count: 3 noise sqrt(ln n / n),
/// n at least 3.
double NoiseEpsilon(double noise, Eigen::Index samples);

/// One point of the grid: absolute sigma, multipliers of the data's C and epsilon, offsets.
struct GridPoint {
  double sigma = 0.1;  // [m]
  double c_factor = 1.0;
  double epsilon_factor = 1.0;
  std::vector<double> offsets;  // [m]

  [[nodiscard]] bool operator==(const GridPoint&) const = default;
};

/// The grid's axes, each tried in this order (the first value of each is the start).
struct SearchGrid {
  std::vector<double> sigmas;                    // [m]
  std::vector<double> c_factors;                 // of LabelScaleC; {1} when C is fixed
  std::vector<double> epsilon_factors;           // of NoiseEpsilon; {1} when epsilon is fixed
  std::vector<std::vector<double>> offset_sets;  // [m]
  bool fixed_c = false;                          // --C or the paper preset
  bool fixed_epsilon = false;                    // --epsilon or the paper preset

  [[nodiscard]] std::size_t size() const {
    return sigmas.size() * c_factors.size() * epsilon_factors.size() * offset_sets.size();
  }
  [[nodiscard]] GridPoint First() const {
    return {sigmas.front(), c_factors.front(), epsilon_factors.front(), offset_sets.front()};
  }
};

/// The grid of `options` for data of `scale`. paper: one point. auto: offsets from the
/// noise, sigma on a ladder between the sampling resolution and the data's extent, C and
/// epsilon as multiples of LabelScaleC and NoiseEpsilon (multiples, so that the search
/// subsample and the final fit, which differ in size, use the same rule). Options that are
/// set replace their axis by their value.
SearchGrid MakeSearchGrid(const FitOptions& options, const CloudScale& scale);

/// The SVR parameters of grid point `g` on training set `set`.
SvrParameters ResolveParameters(const GridPoint& g, const SearchGrid& grid, const FitOptions& options,
                                const CloudScale& scale, const TrainingSet& set);

struct SearchResult {
  GridPoint best;
  double best_work = 0.0;                // work of the best candidate's search fit
  Eigen::Index search_points = 0;        // surface points of the search subsample
  std::vector<FitCandidate> candidates;  // every candidate fitted, in order
};

/// The coordinate search: sigma (with the first C and epsilon factors), sigma refined half a
/// ladder step either side of the best, then C, epsilon and offsets one at a time from the
/// best so far; each candidate fitted on a subsample of at most kSearchPoints surface points
/// of `surface` (validated) with `training`. Before each candidate after the first the
/// search checks that the work spent, a candidate as costly as the costliest so far and the
/// final fit predicted from it still fit in `budget`; it adds what it spends to budget.spent.
/// `sigma_settled`, when given, is called once the sigma stages are done and C, epsilon or
/// offsets are still to be searched, with the search so far and the budget as it stands: a
/// caller can start the final fit of the best so far then, beside the rest of the search (it
/// is the final fit when the rest changes neither the best nor FinalSurfacePoints).
using SigmaSettled = std::function<void(const SearchResult& so_far, const WorkBudget& budget)>;
SearchResult SearchParameters(const SurfaceCloud& surface, const TrainingOptions& training, const SearchGrid& grid,
                              const FitOptions& options, const CloudScale& scale, WorkBudget& budget,
                              const SigmaSettled& sigma_settled = {});

/// The surface points the final fit can afford after the search: at most `max_surface_points`,
/// fewer (work ~ samples^2) when the best candidate's search fit predicts that the final fit
/// overruns what `budget` has left, never fewer than the search used.
int FinalSurfacePoints(const SearchResult& search, const WorkBudget& budget, int max_surface_points);

}  // namespace internal
}  // namespace glide
