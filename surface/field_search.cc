// The hyper-parameter search of the auto preset.

#include "surface/field_search.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <limits>
#include <set>
#include <tuple>
#include <utility>

#include "surface/ordered_trials_internal.h"

namespace glide::internal {
namespace {

// The paper gives no offsets; with its epsilon = 1 cm every label of an offset below 1 cm
// lies inside the tube (no support vectors, a constant field), so the paper preset uses
// +/-2 cm and +/-5 cm (docs/method.md section 1).
const std::vector<double> kPaperOffsets = {0.02, 0.05};  // [m]
constexpr double kPaperSigma = 0.2;                      // [m]
constexpr double kPaperC = 100.0;
constexpr double kPaperEpsilon = 0.01;  // [m]

// auto's offset: this many noise estimates, clamped to [kMinAutoOffset, kMaxAutoOffset].
constexpr double kAutoOffsetNoises = 5.0;
constexpr double kMinAutoOffset = 0.01;  // [m]
constexpr double kMaxAutoOffset = 0.03;  // [m]
// auto's C and epsilon factors, in the order tried (the first is the start of the search).
constexpr double kCFactors[] = {3.0, 1.0, 10.0};
constexpr double kEpsilonFactors[] = {3.0, 1.0};
// auto's sigma ladder: kSigmaLadderTop / kSigmaStep^k while above kSigmaLadderEnd
// (0.2 m down to 3 cm), keeping the kernels that span at least kMinSigmaSpacings spacings of
// the subsample and at most kMaxSigmaExtents times the data's extent. Not below 3 cm: on
// depth frames the held-out score, dominated by the rounded crease where a visible wall meets
// the face, asks for narrower kernels that then fit the noise on the face (mirror frame,
// seed 41: sigma 1.9 cm gave 0.82 mm RMS against the truth, 3.1 cm 0.48 mm).
constexpr double kSigmaLadderTop = 0.2;    // [m]
constexpr double kSigmaLadderEnd = 0.025;  // [m]
constexpr double kSigmaStep = 1.6;         // ratio between neighbours of the ladder
constexpr double kMinSigmaSpacings = 4.0;
constexpr double kMaxSigmaExtents = 2.0;
// When no rung qualifies: half the extent, clamped to [kMinFallbackSigma, kMaxFallbackSigma].
constexpr double kFallbackSigmaExtents = 0.5;
constexpr double kMinFallbackSigma = 0.01;  // [m]
constexpr double kMaxFallbackSigma = 0.2;   // [m]
constexpr int kSearchPoints = 600;          // surface points of the search subsample, at most

// The rungs of the sigma ladder for data of `scale` trained on at most `max_points` points.
std::vector<double> SigmaLadder(const CloudScale& scale, int max_points) {
  const double area = std::pow(0.5 * scale.extent, 2.0) * 2.0;  // footprint, from the diagonal
  const double subsample_spacing =
      std::max(scale.spacing, std::sqrt(area / static_cast<double>(std::max(1, max_points))));
  std::vector<double> sigmas;
  for (double s = kSigmaLadderTop; s > kSigmaLadderEnd; s /= kSigmaStep) {
    if (s >= kMinSigmaSpacings * subsample_spacing && s <= kMaxSigmaExtents * scale.extent) sigmas.push_back(s);
  }
  if (sigmas.empty()) sigmas = {std::clamp(kFallbackSigmaExtents * scale.extent, kMinFallbackSigma, kMaxFallbackSigma)};
  return sigmas;
}

// The search's state: the best grid point so far and what the candidates cost. Try() fits one
// grid point (once), unless the budget cannot afford it.
class ParameterSearch {
 public:
  ParameterSearch(const SurfaceCloud& surface, const TrainingOptions& training, const SearchGrid& grid,
                  const FitOptions& options, const CloudScale& scale, WorkBudget& budget)
      : surface_(surface), small_(training), grid_(grid), options_(options), scale_(scale), budget_(budget) {
    small_.max_surface_points = std::min(options.max_points, kSearchPoints);
    result_.best = grid.First();
  }

  /// Tries the grid points of one stage of the search in order (those tried before are
  /// left out), each fitted unless the budget cannot afford it; fits run in parallel
  /// (TryInOrder), with the outcome of trying them one after another.
  void TryStage(const std::vector<GridPoint>& stage);
  [[nodiscard]] const GridPoint& best() const { return result_.best; }
  [[nodiscard]] const SearchResult& so_far() const { return result_; }
  [[nodiscard]] SearchResult Result() && { return std::move(result_); }

 private:
  [[nodiscard]] bool Affords(const GridPoint& g) const;
  [[nodiscard]] FitCandidate Fit(const GridPoint& g) const;
  void Keep(const GridPoint& g, FitCandidate c);

  const SurfaceCloud& surface_;
  TrainingOptions small_;  // the search subsample's training options
  const SearchGrid& grid_;
  const FitOptions& options_;
  const CloudScale& scale_;
  WorkBudget& budget_;
  double worst_ = 0.0;   // work of the costliest candidate so far
  double growth_ = 1.0;  // predicted work of the final fit over that of its search fit
  double best_score_ = std::numeric_limits<double>::infinity();
  std::set<std::tuple<double, double, double, std::vector<double>>> tried_;
  SearchResult result_;
};

// libsvm's iterations grow about linearly with C (measured 6.7k, 17k and 49k at C = 0.1, 0.3
// and 1 on the analytic wave): a candidate with a larger C factor is predicted to cost
// proportionally more than the costliest so far. A candidate is tried only if, should it win,
// its own final fit at the full subsample would still fit (a winner the budget cannot refit
// at full size is no win), and so would the best so far's. The first is always tried.
bool ParameterSearch::Affords(const GridPoint& g) const {
  const double predicted = worst_ * std::max(1.0, g.c_factor / grid_.c_factors.front());
  return result_.candidates.empty() ||
         !(budget_.spent + predicted + std::max(predicted, result_.best_work) * growth_ > budget_.total);
}

void ParameterSearch::TryStage(const std::vector<GridPoint>& stage) {
  std::vector<GridPoint> fresh;
  for (const GridPoint& g : stage) {
    if (tried_.emplace(g.sigma, g.c_factor, g.epsilon_factor, g.offsets).second) fresh.push_back(g);
  }
  TryInOrder(
      fresh.size(), [&](std::size_t i) { return Affords(fresh[i]); }, [&](std::size_t i) { return Fit(fresh[i]); },
      [&](std::size_t i, FitCandidate c) { Keep(fresh[i], std::move(c)); },
      [&](std::size_t i) {
        // Skipped; a cheaper one later may still fit.
        spdlog::debug("fit candidate sigma {} C x{} epsilon x{} skipped: over the work budget", fresh[i].sigma,
                      fresh[i].c_factor, fresh[i].epsilon_factor);
      });
}

FitCandidate ParameterSearch::Fit(const GridPoint& g) const {
  TrainingOptions o = small_;
  o.offsets = g.offsets;
  const TrainingSet set = BuildTrainingSet(surface_, o);
  const SvrParameters p = ResolveParameters(g, grid_, options_, scale_, set);
  const auto t0 = std::chrono::steady_clock::now();
  TrainCost cost;
  const DistanceField field = TrainField(set, p, options_.solver_tolerance, &cost);
  FitCandidate c;
  c.fit_time_s = SecondsSince(t0);
  c.iterations = cost.iterations;
  c.work = cost.work;
  c.params = p;
  c.offsets = g.offsets;
  c.surface_points = set.surface_points;
  c.training_samples = set.x.cols();
  c.support_vectors = field.size();
  c.validation = Validate(field, set);
  c.score = ValidationScore(c.validation);
  return c;
}

void ParameterSearch::Keep(const GridPoint& g, FitCandidate c) {
  budget_.spent += c.work;
  worst_ = std::max(worst_, c.work);
  result_.search_points = c.surface_points;
  // Predicted size of the final set: surface points scale with max_points, the set with them.
  const double ratio = static_cast<double>(std::min<Eigen::Index>(options_.max_points, surface_.size())) /
                       static_cast<double>(std::max<Eigen::Index>(1, c.surface_points));
  growth_ = std::max(1.0, ratio * ratio);
  if (c.score < best_score_ * (1.0 - kScoreMargin) || result_.candidates.empty()) {
    best_score_ = c.score;
    result_.best = g;
    result_.best_work = c.work;
  }
  spdlog::debug(
      "fit candidate sigma {} C {:.3g} epsilon {:.3g} offset {}: {} samples, {} SV, {} iterations, "
      "{:.2f} s, validation RMS {:.3f} mm, normal RMS {:.2f} deg, score {:.3f}",
      c.params.sigma, c.params.C, c.params.epsilon, g.offsets.front(), c.training_samples, c.support_vectors,
      c.iterations, c.fit_time_s, c.validation.rms_m * 1e3, c.validation.normal_rms_deg, c.score);
  result_.candidates.push_back(std::move(c));
}

}  // namespace

double LabelScaleC(const Eigen::VectorXd& y) {
  const double mean = y.mean();
  const double sd = std::sqrt(std::max(0.0, (y.array() - mean).square().mean()));
  return std::max(std::abs(mean + 3.0 * sd), std::abs(mean - 3.0 * sd));
}

double NoiseEpsilon(double noise, Eigen::Index samples) {
  const auto n = static_cast<double>(std::max<Eigen::Index>(samples, 3));
  return 3.0 * noise * std::sqrt(std::log(n) / n);
}

SearchGrid MakeSearchGrid(const FitOptions& options, const CloudScale& scale) {
  SearchGrid grid;
  grid.c_factors.assign(std::begin(kCFactors), std::end(kCFactors));
  grid.epsilon_factors.assign(std::begin(kEpsilonFactors), std::end(kEpsilonFactors));
  if (options.preset == FieldPreset::kPaper) {
    grid.sigmas = {kPaperSigma};
    grid.offset_sets = {kPaperOffsets};
  } else {
    grid.offset_sets = {{std::clamp(kAutoOffsetNoises * scale.noise, kMinAutoOffset, kMaxAutoOffset)}};
    grid.sigmas = SigmaLadder(scale, options.max_points);
  }
  if (options.sigma) grid.sigmas = {*options.sigma};
  if (!options.offsets.empty()) grid.offset_sets = {options.offsets};
  // Fixed values (paper preset or flags) replace the factors.
  grid.fixed_c = options.C.has_value() || options.preset == FieldPreset::kPaper;
  grid.fixed_epsilon = options.epsilon.has_value() || options.preset == FieldPreset::kPaper;
  if (grid.fixed_c) grid.c_factors = {1.0};
  if (grid.fixed_epsilon) grid.epsilon_factors = {1.0};
  return grid;
}

SvrParameters ResolveParameters(const GridPoint& g, const SearchGrid& grid, const FitOptions& options,
                                const CloudScale& scale, const TrainingSet& set) {
  SvrParameters p;
  p.sigma = g.sigma;
  p.C = options.C ? *options.C : grid.fixed_c ? kPaperC : g.c_factor * LabelScaleC(set.y);
  p.epsilon = options.epsilon      ? *options.epsilon
              : grid.fixed_epsilon ? kPaperEpsilon
                                   : std::clamp(g.epsilon_factor * NoiseEpsilon(scale.noise, set.x.cols()), kMinEpsilon,
                                                std::max(kMinEpsilon, scale.noise));
  return p;
}

SearchResult SearchParameters(const SurfaceCloud& surface, const TrainingOptions& training, const SearchGrid& grid,
                              const FitOptions& options, const CloudScale& scale, WorkBudget& budget,
                              const SigmaSettled& sigma_settled) {
  ParameterSearch search(surface, training, grid, options, scale, budget);
  const GridPoint start = grid.First();
  std::vector<GridPoint> stage;
  for (double s : grid.sigmas) stage.push_back({s, start.c_factor, start.epsilon_factor, start.offsets});
  search.TryStage(stage);
  if (grid.sigmas.size() > 1) {
    const double lo = *std::min_element(grid.sigmas.begin(), grid.sigmas.end());
    const double hi = *std::max_element(grid.sigmas.begin(), grid.sigmas.end());
    const double centre = search.best().sigma;
    stage.clear();
    for (double f : {1.0 / std::sqrt(kSigmaStep), std::sqrt(kSigmaStep)}) {
      const double s = centre * f;
      if (s >= lo && s <= hi) stage.push_back({s, start.c_factor, start.epsilon_factor, start.offsets});
    }
    search.TryStage(stage);
  }
  if (sigma_settled && grid.c_factors.size() * grid.epsilon_factors.size() * grid.offset_sets.size() > 1) {
    sigma_settled(search.so_far(), budget);
  }
  // C, epsilon and offsets, one axis at a time from the best so far. Within a stage only the
  // stage's own axis varies, so every candidate of it can be made from the best at its start.
  const auto along = [&](std::size_t count, auto&& set_axis) {
    stage.clear();
    for (std::size_t i = 1; i < count; ++i) {
      GridPoint g = search.best();
      set_axis(g, i);
      stage.push_back(std::move(g));
    }
    search.TryStage(stage);
  };
  along(grid.c_factors.size(), [&](GridPoint& g, std::size_t i) { g.c_factor = grid.c_factors[i]; });
  along(grid.epsilon_factors.size(), [&](GridPoint& g, std::size_t i) { g.epsilon_factor = grid.epsilon_factors[i]; });
  along(grid.offset_sets.size(), [&](GridPoint& g, std::size_t i) { g.offsets = grid.offset_sets[i]; });
  return std::move(search).Result();
}

int FinalSurfacePoints(const SearchResult& search, const WorkBudget& budget, int max_surface_points) {
  const double remaining = budget.Left();
  const double ratio = remaining > 0.0 && search.best_work > 0.0 ? std::sqrt(remaining / search.best_work) : 1.0;
  const auto affordable = static_cast<int>(static_cast<double>(search.search_points) * ratio);
  if (affordable >= max_surface_points) return max_surface_points;
  return std::max(static_cast<int>(search.search_points), affordable);
}

}  // namespace glide::internal
