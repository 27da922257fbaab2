// The fine level of the auto preset.

#include "surface/fine_level.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <limits>
#include <utility>

#include "surface/field_validation.h"
#include "surface/ordered_trials_internal.h"
#include "surface/point_grid.h"

namespace glide::internal {
namespace {

constexpr double kFineSigmaFractions[] = {1.0 / 2.0, 1.0 / 3.0, 1.0 / 5.0};  // of the coarse sigma, tried in order
constexpr double kCreaseCos = 0.7071067811865476;  // cos 45 deg: normals this far apart meet in a crease
constexpr double kCreaseReach = 1.5;               // crease band: within this many fine sigmas of a crease
constexpr double kFineCFactor = 3.0;               // C = 3 x the label-scale C of the residual
constexpr double kFineEpsilonFactor = 3.0;         // epsilon = 3 x the noise epsilon

// The near-surface samples of a training set (the shell left out), the coarse field's
// residual at each and the crease distance of each surface point.
struct NearSamples {
  Eigen::Matrix3Xd x;          // 3 x S' [m]
  Eigen::VectorXd residual;    // S' [m]
  std::vector<double> crease;  // per training surface point [m] (CreaseDistances)
};

// Whether near sample i of `set` came from a surface point within kCreaseReach sigma of a crease.
bool InBand(const TrainingSet& set, const std::vector<double>& crease, Eigen::Index i, double sigma) {
  const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
  return j >= 0 && crease[static_cast<std::size_t>(j)] < kCreaseReach * sigma;
}

// libsvm's b is set by the free support vectors in the crease band; away from it the level is
// b alone, a constant shift of the whole field. Re-centres it so the level averages 0 over the
// samples outside the band, where its target is 0.
void Recentre(FieldLevel& level, const TrainingSet& set, const NearSamples& near, double sigma) {
  const DistanceField alone(std::vector<FieldLevel>{level}, set.region);
  double sum = 0.0;
  Eigen::Index count = 0;
  for (Eigen::Index i = 0; i < near.x.cols(); ++i) {
    if (InBand(set, near.crease, i, sigma)) continue;
    sum += alone.EvaluateReference(near.x.col(i)).gamma;
    ++count;
  }
  if (count > 0) level.b -= sum / static_cast<double>(count);
}

// The fine level of one sigma, as a candidate, and the two-level field it makes; nothing when
// the band holds no residual (no crease: nothing for a fine level to do).
std::optional<std::pair<FitCandidate, DistanceField>> FitFine(const DistanceField& coarse, const TrainingSet& set,
                                                              const NearSamples& near, double sigma,
                                                              const CloudScale& scale, const FitOptions& options) {
  const Eigen::Index n = near.x.cols();
  Eigen::VectorXd target = Eigen::VectorXd::Zero(n);
  Eigen::Index band = 0;
  for (std::size_t j = 0; j < near.crease.size(); ++j) band += near.crease[j] < kCreaseReach * sigma;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (InBand(set, near.crease, i, sigma)) target[i] = near.residual[i];
  }
  const double c = kFineCFactor * LabelScaleC(target);
  if (!(c > 0.0)) return std::nullopt;
  SvrParameters p;
  p.sigma = sigma;
  p.C = c;
  p.epsilon =
      std::clamp(kFineEpsilonFactor * NoiseEpsilon(scale.noise, n), kMinEpsilon, std::max(kMinEpsilon, scale.noise));
  const auto t0 = std::chrono::steady_clock::now();
  TrainCost cost;
  FieldLevel level = TrainLevel(near.x, target, p, options.solver_tolerance, &cost);
  Recentre(level, set, near, sigma);
  FitCandidate cand;
  cand.level = 1;
  cand.fit_time_s = SecondsSince(t0);
  cand.iterations = cost.iterations;
  cand.work = cost.work;
  cand.params = p;
  cand.surface_points = band;
  cand.training_samples = n;
  cand.support_vectors = level.coefficients.size();
  std::vector<FieldLevel> levels = coarse.levels();
  levels.push_back(std::move(level));
  DistanceField field(std::move(levels), set.region);
  cand.validation = Validate(field, set);
  cand.score = ValidationScore(cand.validation);
  return std::make_pair(std::move(cand), std::move(field));
}

}  // namespace

std::vector<double> CreaseDistances(const TrainingSet& set, double reach) {
  const Eigen::Index m = set.surface_normals.cols();
  std::vector<Eigen::Index> first(static_cast<std::size_t>(m), -1);  // the surface sample of each point
  for (Eigen::Index i = 0; i < set.x.cols(); ++i) {
    const Eigen::Index j = set.source[static_cast<std::size_t>(i)];
    if (j >= 0 && first[static_cast<std::size_t>(j)] < 0) first[static_cast<std::size_t>(j)] = i;
  }
  Eigen::Matrix3Xd points(3, m);
  for (Eigen::Index j = 0; j < m; ++j) points.col(j) = set.x.col(first[static_cast<std::size_t>(j)]);
  const double infinity = std::numeric_limits<double>::infinity();
  std::vector<double> distance(static_cast<std::size_t>(m), infinity);
  const PointGrid grid(points, reach);
  for (Eigen::Index j = 0; j < m; ++j) {
    double& d_j = distance[static_cast<std::size_t>(j)];
    const Eigen::Vector3d p_j = points.col(j);
    for (Eigen::Index i : grid.Candidates(p_j)) {
      if (i == j || set.surface_normals.col(i).dot(set.surface_normals.col(j)) >= kCreaseCos) continue;
      d_j = std::min(d_j, (Eigen::Vector3d(points.col(i)) - p_j).norm());
    }
    if (!(d_j < reach)) d_j = infinity;
  }
  return distance;
}

std::vector<double> FineSigmas(const TrainingSet& set, double coarse_sigma, const CloudScale& scale,
                               const FitOptions& options) {
  const double min_sigma = std::max(set.spacing, scale.spacing);
  std::vector<double> sigmas;
  if (options.fine_sigma) {
    sigmas = {*options.fine_sigma};
  } else {
    for (double f : kFineSigmaFractions) {
      if (coarse_sigma * f >= min_sigma) sigmas.push_back(coarse_sigma * f);
    }
  }
  spdlog::debug("fine level: {} sigmas from {} m (voxel {} m, spacing {} m)", sigmas.size(), min_sigma, set.spacing,
                scale.spacing);
  return sigmas;
}

FineChoice FineLevel(const DistanceField& coarse, const TrainingSet& set, double coarse_sigma, const CloudScale& scale,
                     const FitOptions& options, double left, std::vector<FitCandidate>& candidates) {
  FineChoice choice;
  const std::vector<double> sigmas = FineSigmas(set, coarse_sigma, scale, options);
  if (sigmas.empty() || set.surface_normals.cols() == 0) return choice;
  NearSamples near;
  near.crease = CreaseDistances(set, kCreaseReach * *std::max_element(sigmas.begin(), sigmas.end()));
  near.x = set.x.leftCols(set.x.cols() - set.shell_points);
  near.residual.resize(near.x.cols());
  for (Eigen::Index i = 0; i < near.x.cols(); ++i) {
    near.residual[i] = set.y[i] - coarse.EvaluateReference(near.x.col(i)).gamma;
  }
  double best_score = ValidationScore(Validate(coarse, set));
  double worst = 0.0;  // work of the costliest fine fit so far
  TryInOrder(
      sigmas.size(), [&](std::size_t) { return !(worst > 0.0 ? choice.work + worst > left : !(left > 0.0)); },
      [&](std::size_t i) { return FitFine(coarse, set, near, sigmas[i], scale, options); },
      [&](std::size_t, std::optional<std::pair<FitCandidate, DistanceField>> fitted) {
        if (!fitted) return;
        auto& [cand, field] = *fitted;
        choice.work += cand.work;
        worst = std::max(worst, cand.work);
        spdlog::debug(
            "fine level sigma {} C {:.3g} epsilon {:.3g}: {} crease points, {} SV, {} iterations, {:.2f} s, "
            "validation RMS {:.3f} mm, normal RMS {:.2f} deg, score {:.3f} (coarse alone or best {:.3f})",
            cand.params.sigma, cand.params.C, cand.params.epsilon, cand.surface_points, cand.support_vectors,
            cand.iterations, cand.fit_time_s, cand.validation.rms_m * 1e3, cand.validation.normal_rms_deg, cand.score,
            best_score);
        if (options.fine_sigma || cand.score < best_score * (1.0 - kScoreMargin)) {
          best_score = cand.score;
          choice.chosen = true;
          choice.field = std::move(field);
          choice.params = cand.params;
          choice.crease_points = cand.surface_points;
        }
        candidates.push_back(std::move(cand));
      },
      [&](std::size_t i) { spdlog::debug("fine level sigma {} skipped: over the work budget", sigmas[i]); });
  return choice;
}

}  // namespace glide::internal
