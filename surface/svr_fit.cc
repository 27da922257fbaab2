// The distance-field fit: one piece (search, final fit, fine level), or auto's pieced field.

#include "surface/svr_fit.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <iterator>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "surface/fine_level.h"
#include "surface/piece_split.h"

namespace glide {
namespace {

const std::vector<double> kDefaultShell = {0.03, 0.06, 0.10};  // [m]
// Share of auto's work budget kept for the fine level: a fine fit (the crease band's residual,
// a few hundred support vectors) costs about 1e6-2e6 work units, 2 % of the default budget
// pays for all its candidates.
constexpr double kFineShare = 0.02;
// The one-piece fit the split is compared with gets kOnePieceShare of the work budget; the
// pieces, fitted while it does its final fit, share the rest, each side kMinSideShare of it at
// least, the face what the sides leave.
constexpr double kOnePieceShare = 0.5;
constexpr double kMinSideShare = 0.1;
constexpr double kMinPieceBudgetS = 1e-3;  // [s] a piece's time budget at least (a positive budget)
constexpr int kValidationPoints = 1000;    // held-out surface points, at most

TrainingOptions TrainingOptionsFor(const FitOptions& options) {
  TrainingOptions training;
  training.shell_heights = options.shell_heights.value_or(kDefaultShell);
  training.max_surface_points = options.max_points;
  training.max_validation_points = kValidationPoints;
  training.seed = options.seed;
  training.min_gradient_norm = options.min_gradient_norm;
  training.consistent_offset_labels = options.preset == FieldPreset::kAuto;
  return training;
}

// A final fit and what it cost.
struct FinalFit {
  DistanceField field;
  TrainCost cost;
  double seconds = 0.0;
};

FinalFit TrainFinal(const TrainingSet& set, const SvrParameters& params, const FitOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  FinalFit f;
  f.field = TrainField(set, params, options.solver_tolerance, &f.cost);
  f.seconds = internal::SecondsSince(t0);
  return f;
}

// The final coarse fit of the chosen parameters on `set`, into fit.field and its statistics;
// `early` when it was made already (EarlyFinal).
void FitFinal(FieldFit& fit, const TrainingSet& set, const SvrParameters& params, const FitOptions& options,
              std::optional<FinalFit> early) {
  FinalFit f = early ? std::move(*early) : TrainFinal(set, params, options);
  fit.field = std::move(f.field);
  fit.stats.fit_time_s = f.seconds;
  fit.stats.final_work = f.cost.work;
  fit.stats.final_iterations = f.cost.iterations;
  spdlog::debug("final fit: sigma {} C {:.3g} epsilon {:.3g}: {} samples, {} SV, {} iterations, {:.2f} s{}",
                params.sigma, params.C, params.epsilon, set.x.cols(), fit.field.size(), f.cost.iterations, f.seconds,
                early ? " (started when the sigma stages were done)" : "");
  fit.params = params;
  fit.stats.relabelled = set.relabelled;
}

// The final fit of the best candidate after the search's sigma stages, started then and run
// beside the rest of the search (C, epsilon, offsets), which usually changes neither the best
// nor the final fit's size: then it is the final fit, made earlier; otherwise it is wasted
// work and the final fit is made as usual. Either way the fit is the same. The destructor
// waits for the fit, which holds copies of everything it reads.
class EarlyFinal {
 public:
  EarlyFinal() = default;
  EarlyFinal(const EarlyFinal&) = delete;
  EarlyFinal& operator=(const EarlyFinal&) = delete;
  ~EarlyFinal() { group_.wait(); }

  void Start(const internal::GridPoint& best, int surface_points, TrainingOptions training, SurfaceCloud surface,
             internal::SearchGrid grid, FitOptions options, CloudScale scale) {
    best_ = best;
    surface_points_ = surface_points;
    training.max_surface_points = surface_points;
    training.offsets = best.offsets;
    group_.run([this, training = std::move(training), surface = std::move(surface), grid = std::move(grid),
                options = std::move(options), scale] {
      try {
        const TrainingSet set = BuildTrainingSet(surface, training);
        fit_ = TrainFinal(set, internal::ResolveParameters(best_, grid, options, scale, set), options);
      } catch (...) {
        error_ = std::current_exception();
      }
    });
  }

  // The final fit when it is this one's (the same best and size, and it succeeded), after it
  // is done; nothing otherwise.
  std::optional<FinalFit> Take(const internal::GridPoint& best, int surface_points) {
    if (!(best == best_ && surface_points == surface_points_)) return std::nullopt;
    group_.wait();
    if (error_ || !fit_) return std::nullopt;
    return std::move(fit_);
  }

 private:
  tbb::task_group group_;
  internal::GridPoint best_;
  int surface_points_ = 0;
  std::optional<FinalFit> fit_;
  std::exception_ptr error_;
};

// Adds the fine level to fit.field when FineLevel chooses one; `left` is its work budget.
void AddFineLevel(FieldFit& fit, const TrainingSet& set, const CloudScale& scale, const FitOptions& options,
                  double left) {
  const internal::FineChoice fine =
      internal::FineLevel(fit.field, set, fit.params.sigma, scale, options, left, fit.stats.candidates);
  fit.stats.fine_work = fine.work;
  fit.stats.crease_points = fine.crease_points;
  if (fine.chosen) {
    fit.field = *fine.field;
    fit.fine_params.push_back(fine.params);
  }
}

// One piece, up to its final fit: the validated surface, its scale, the search's choice and
// the training options of the final fit (SearchOnePiece); then the final fit and the fine level
// (FinishOnePiece). FitPieced builds the final training set in between: the pieces train on
// what it does not hold out.
struct OnePiece {
  std::chrono::steady_clock::time_point start;
  SurfaceCloud surface;
  TrainingOptions training;  // of the final fit (offsets and surface points chosen)
  internal::SearchGrid grid;
  internal::GridPoint best;
  bool searched = false;
  bool fine_stage = false;
  double budget = 0.0;  // [work units] the whole budget of this piece
  FieldFit fit;         // scale, budget, candidates and search work so far
  std::unique_ptr<EarlyFinal> early;  // started beside the search's last stages
};

OnePiece SearchOnePiece(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  OnePiece one;
  one.start = std::chrono::steady_clock::now();
  const internal::FixedFloatingPointMode fp_mode;
  one.surface = ValidatedSurface(cloud, what);
  const CloudScale scale = EstimateScale(one.surface, options.seed);
  one.training = TrainingOptionsFor(options);
  FieldFit& fit = one.fit;
  fit.stats.scale = scale;
  fit.stats.input_points = cloud.size();
  fit.shell_heights = one.training.shell_heights;
  one.budget = internal::WorkBudget::FromSeconds(options.time_budget_s).total;
  fit.stats.work_budget = one.budget;
  // auto keeps kFineShare of the budget for the fine level; the coarse search and final fit
  // plan with the rest (and whatever they leave over goes to the fine level too).
  one.fine_stage = options.preset == FieldPreset::kAuto && options.fine_levels;
  internal::WorkBudget coarse{one.budget * (one.fine_stage ? 1.0 - kFineShare : 1.0)};
  one.grid = internal::MakeSearchGrid(options, scale);
  one.searched = one.grid.size() > 1;
  one.best = one.grid.First();
  if (one.searched) {
    // Search on a smaller subsample, then fit the winner on the full one.
    one.early = std::make_unique<EarlyFinal>();
    const auto start_final = [&](const internal::SearchResult& so_far, const internal::WorkBudget& now) {
      one.early->Start(so_far.best, internal::FinalSurfacePoints(so_far, now, one.training.max_surface_points),
                       one.training, one.surface, one.grid, options, scale);
    };
    internal::SearchResult result =
        internal::SearchParameters(one.surface, one.training, one.grid, options, scale, coarse, start_final);
    one.best = result.best;
    fit.stats.candidates = std::move(result.candidates);
    fit.stats.search_work = coarse.spent;
    const int final_points = internal::FinalSurfacePoints(result, coarse, one.training.max_surface_points);
    if (final_points < one.training.max_surface_points) {
      spdlog::debug("final fit limited to {} surface points by the work budget", final_points);
    }
    one.training.max_surface_points = final_points;
  }
  one.training.offsets = one.best.offsets;
  return one;
}

FieldFit FinishOnePiece(OnePiece one, const TrainingSet& set, const FitOptions& options) {
  const internal::FixedFloatingPointMode fp_mode;
  FieldFit& fit = one.fit;
  std::optional<FinalFit> early;
  if (one.early) early = one.early->Take(one.best, one.training.max_surface_points);
  FitFinal(fit, set, internal::ResolveParameters(one.best, one.grid, options, fit.stats.scale, set), options,
           std::move(early));
  if (one.fine_stage) {
    // The fine level gets what the search and the final fit left of the budget (unbudgeted
    // when nothing was searched, like the coarse fit): FineLevel starts a fit only while the
    // work left covers the costliest fine fit so far (a fine fit costs about 1 % of a coarse one).
    const double left = one.searched ? one.budget - fit.stats.search_work - fit.stats.final_work
                                     : std::numeric_limits<double>::infinity();
    AddFineLevel(fit, set, fit.stats.scale, options, left);
  }
  fit.offsets = one.best.offsets;
  fit.stats.surface_points = set.surface_points;
  fit.stats.shell_points = set.shell_points;
  fit.stats.training_samples = set.x.cols();
  fit.stats.support_vectors = fit.field.size();
  fit.stats.validation = Validate(fit.field, set);
  fit.stats.total_time_s = internal::SecondsSince(one.start);
  return std::move(one.fit);
}

// One piece: search (auto), final fit, fine level (auto).
FieldFit FitOnePiece(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  OnePiece one = SearchOnePiece(cloud, options, what);
  const TrainingSet set = BuildTrainingSet(one.surface, one.training);
  return FinishOnePiece(std::move(one), set, options);
}

double Work(const FieldFit& fit) { return fit.stats.search_work + fit.stats.final_work + fit.stats.fine_work; }

PieceSummary Summary(const std::string& name, Eigen::Index points, const FieldFit& fit) {
  PieceSummary p;
  p.name = name;
  p.input_points = points;
  p.params = fit.params;
  p.levels = fit.field.level_count();
  p.support_vectors = fit.field.size();
  p.total_time_s = fit.stats.total_time_s;
  p.work = Work(fit);
  p.validation = fit.stats.validation;
  return p;
}

// The fits of the pieces of a split: the sides first (small), each with its share of `left`
// [work units], then the face with what they leave.
struct PieceFits {
  std::vector<SurfaceCloud> side_clouds;
  std::vector<FieldFit> sides;
  SurfaceCloud face_cloud;
  FieldFit face;
  std::vector<PieceSummary> summaries;  // the face's, then the sides'
};

PieceFits FitPieces(const SurfaceCloud& surface, const internal::NormalSplit& split,
                    const internal::PieceTraining& training, const FitOptions& options, const std::string& what,
                    double left) {
  FitOptions piece_options = options;
  piece_options.split_pieces = false;
  auto piece_points = static_cast<Eigen::Index>(training.face.size());
  for (const auto& side : training.sides) piece_points += static_cast<Eigen::Index>(side.size());
  PieceFits fits;
  const double pieces_work = std::max(0.0, left);
  for (std::size_t k = 0; k < training.sides.size(); ++k) {
    const auto points = static_cast<Eigen::Index>(training.sides[k].size());
    const double share = std::max(kMinSideShare, static_cast<double>(points) / static_cast<double>(piece_points));
    piece_options.time_budget_s = std::max(kMinPieceBudgetS, share * pieces_work / kReferenceWorkPerSecond);
    const std::string name = fmt::format("side {}", k + 1);
    fits.side_clouds.push_back(internal::Subcloud(surface, split.normals, training.sides[k]));
    fits.sides.push_back(FitOnePiece(fits.side_clouds.back(), piece_options, what + " (" + name + ")"));
    fits.summaries.push_back(Summary(name, points, fits.sides.back()));
    left -= Work(fits.sides.back());
  }
  piece_options.time_budget_s = std::max(kMinPieceBudgetS, left / kReferenceWorkPerSecond);
  fits.face_cloud = internal::Subcloud(surface, split.normals, training.face);
  fits.face = FitOnePiece(fits.face_cloud, piece_options, what + " (face)");
  fits.summaries.insert(fits.summaries.begin(),
                        Summary("face", static_cast<Eigen::Index>(training.face.size()), fits.face));
  return fits;
}

// The face's field with each side gated in: a side's trusted box grown to hold all of its
// points, its held-out ones too (they are the side's data, and outside the gate the face's
// field would answer for them).
DistanceField JoinPieces(const PieceFits& fits, const SurfaceCloud& surface, const internal::NormalSplit& split,
                         const internal::PieceTraining& training) {
  std::vector<FieldPiece> gated;
  for (std::size_t k = 0; k < fits.sides.size(); ++k) {
    const SurfaceCloud side = internal::Subcloud(surface, split.normals, split.sides[training.side_of[k]]);
    gated.push_back(
        {fits.sides[k].field.levels(), internal::Enclosing(fits.sides[k].field.trusted_region(), side.points)});
  }
  return DistanceField(fits.face.field.levels(), fits.face.field.trusted_region(), std::move(gated));
}

// The pieced field is kept when its normals are better by the accuracy target's own statistic,
// the p95, and its distances no worse (both by kScoreMargin). Not by ValidationScore: its mean
// square of the angle is dominated by the held-out points near a crease whose perceived
// normals are bent (tens of degrees, below the wall cone, so not relabelled), which the
// one-piece field's rounded crease follows and the pieces' sharp one does not (dev seed 141,
// mirror: normal RMS 10.3 against 10.9 deg, p95 28.4 against 4.2 deg).
bool PiecesPreferred(const ValidationError& one_piece, const ValidationError& pieced) {
  return pieced.rms_m <= one_piece.rms_m * (1.0 + internal::kScoreMargin) &&
         pieced.normal_p95_deg < one_piece.normal_p95_deg * (1.0 - internal::kScoreMargin);
}

// The pieced fit: the face's fit with the joined field and the split's statistics.
FieldFit PiecedFit(PieceFits fits, DistanceField pieced, FieldFit& single, const ValidationError& pieced_validation,
                   Eigen::Index input_points) {
  FieldFit fit = std::move(fits.face);
  fit.field = std::move(pieced);
  fit.pieces = std::move(single.pieces);
  fit.stats.split_outcome = SplitOutcome::kKept;
  fit.stats.one_piece_validation = single.stats.one_piece_validation;
  fit.stats.pieced_validation = pieced_validation;
  fit.stats.validation = pieced_validation;
  fit.stats.split_relabelled = single.stats.split_relabelled;
  fit.stats.split_dropped = single.stats.split_dropped;
  fit.stats.input_points = input_points;
  fit.stats.support_vectors = fit.field.size();
  fit.stats.work_budget = single.stats.work_budget;
  return fit;
}

// auto with split_pieces (docs/method.md, "Pieced field"): the one-piece fit, and the face and
// wall sides fitted each on its own and joined by a max, kept when held-out validation
// prefers them. Both are judged on the one-piece fit's held-out points, which no piece trains on.
FieldFit FitPieced(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  const auto start = std::chrono::steady_clock::now();
  const SurfaceCloud surface = ValidatedSurface(cloud, what);
  const internal::WorkBudget budget = internal::WorkBudget::FromSeconds(options.time_budget_s);
  const internal::NormalSplit split = internal::SplitByNormals(surface);

  // The one-piece fit, with kOnePieceShare of the budget (all of it when there is no wall
  // side to split off); the pieces get the rest. Its search comes first: the pieces train on
  // the points its final training set does not hold out, and both are judged on those. Then
  // its final fit and the pieces' fits run side by side.
  FitOptions one = options;
  one.split_pieces = false;
  one.time_budget_s = options.time_budget_s * (internal::Splittable(split) ? kOnePieceShare : 1.0);
  OnePiece searched = SearchOnePiece(cloud, one, what);
  const TrainingSet one_set = BuildTrainingSet(searched.surface, searched.training);
  const internal::PieceTraining training = internal::TrainingPoints(split, one_set.validation_indices, surface.size());
  const bool split_off = !training.sides.empty() && static_cast<int>(training.face.size()) >= internal::kMinFacePoints;
  FieldFit single;
  PieceFits fits;
  // The pieces get the share of the budget the one-piece fit was not given (it runs at the same
  // time, so what it will leave of its own is not known yet).
  const double pieces_budget = budget.total - searched.budget;
  if (split_off) {
    tbb::parallel_invoke([&] { single = FinishOnePiece(std::move(searched), one_set, one); },
                         [&] { fits = FitPieces(surface, split, training, options, what, pieces_budget); });
  } else {
    single = FinishOnePiece(std::move(searched), one_set, one);
  }
  single.stats.work_budget = budget.total;
  single.stats.split_relabelled = split.relabelled;
  single.stats.split_dropped = split.dropped;
  single.pieces.push_back(Summary("one piece", surface.size(), single));
  const auto one_piece = [&](SplitOutcome outcome) {
    single.stats.split_outcome = outcome;
    single.stats.total_time_s = internal::SecondsSince(start);
    return std::move(single);
  };
  // Judged with the split's normals: a steep perceived normal on the face's plane is a crease
  // artefact, and probing along it would score the rounded one-piece crease as the better fit.
  TrainingSet judged;
  judged.validation_points = one_set.validation_points;
  judged.validation_normals = one_set.validation_normals;
  judged.validation_indices = one_set.validation_indices;
  for (std::size_t j = 0; j < judged.validation_indices.size(); ++j) {
    judged.validation_normals.col(static_cast<Eigen::Index>(j)) = split.normals.col(judged.validation_indices[j]);
  }
  single.stats.one_piece_validation = internal::ValidateOutside(single.field, judged);
  if (!split_off) return one_piece(SplitOutcome::kNoWallSide);

  for (const PieceSummary& p : fits.summaries) single.pieces.push_back(p);
  for (std::size_t k = 0; k < fits.sides.size(); ++k) {
    if (internal::MeetConcavely(fits.sides[k].field, fits.side_clouds[k].points, fits.face.field,
                                fits.face_cloud.points, single.stats.scale.noise)) {
      spdlog::debug("split: side {} meets the face in a concave crease; one piece", k + 1);
      return one_piece(SplitOutcome::kConcaveCrease);
    }
  }
  DistanceField pieced = JoinPieces(fits, surface, split, training);
  const ValidationError pieced_validation = internal::ValidateOutside(pieced, judged);
  single.stats.pieced_validation = pieced_validation;
  spdlog::debug(
      "split: {} face points, {} sides; held-out one piece RMS {:.3f} mm, normal p95 {:.2f} deg; pieced "
      "RMS {:.3f} mm, normal p95 {:.2f} deg",
      training.face.size(), training.sides.size(), single.stats.one_piece_validation.rms_m * 1e3,
      single.stats.one_piece_validation.normal_p95_deg, pieced_validation.rms_m * 1e3,
      pieced_validation.normal_p95_deg);
  if (!PiecesPreferred(single.stats.one_piece_validation, pieced_validation)) {
    return one_piece(SplitOutcome::kValidationPrefersOnePiece);
  }
  FieldFit fit = PiecedFit(std::move(fits), std::move(pieced), single, pieced_validation, cloud.size());
  fit.stats.total_time_s = internal::SecondsSince(start);
  return fit;
}

}  // namespace

const char* ToString(SplitOutcome outcome) {
  // In the order of the enumerators.
  static constexpr const char* kWords[] = {"off", "kept", "no wall side", "concave crease",
                                           "validation prefers one piece"};
  const auto i = static_cast<std::size_t>(outcome);
  return i < std::size(kWords) ? kWords[i] : "?";
}

FieldFit FitDistanceField(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what) {
  options.Validate();
  FieldFit fit = options.preset == FieldPreset::kAuto && options.split_pieces
                     ? FitPieced(cloud, options, what)
                     : FitOnePiece(cloud, options, what);
  fit.options = ToJson(options, {fit.params, fit.fine_params, fit.offsets, fit.shell_heights});
  return fit;
}

}  // namespace glide
