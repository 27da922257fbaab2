#pragma once
// Fitting the distance field: epsilon-SVR with a Gaussian kernel through libsvm
// (docs/method.md section 1), presets `paper` and `auto`. The pieces, one header each:
//   fit_options.h       the options, their validation and their record in the model file
//   svm_adapter.h       one libsvm fit (TrainField) and libsvm's own predictor
//   field_validation.h  held-out validation and the score auto minimises
//   field_search.h      auto's hyper-parameter search within a deterministic work budget
//   fine_level.h        auto's fine level near creases
//   piece_split.h       auto's split into the face and its wall sides
// This header's FitDistanceField runs them in that order.

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/geometry.h"
#include "surface/distance_field.h"
#include "surface/field_search.h"
#include "surface/field_validation.h"
#include "surface/fit_options.h"
#include "surface/svm_adapter.h"
#include "surface/training_set.h"

namespace glide {

/// What auto's split into face and wall sides did (docs/method.md, "Pieced field").
enum class SplitOutcome {
  kOff,                        // not tried: --one-piece or the paper preset
  kKept,                       // the pieced field
  kNoWallSide,                 // one piece: no face and wall side big enough to fit
  kConcaveCrease,              // one piece: a side meets the face in a concave crease
  kValidationPrefersOnePiece,  // one piece: held-out validation prefers it
};

/// "off", "kept", "no wall side", "concave crease", "validation prefers one piece".
const char* ToString(SplitOutcome outcome);

/// One piece of a split fit (auto, docs/method.md "Pieced field").
struct PieceSummary {
  std::string name;               // "one piece", "face", "side 1", ...
  Eigen::Index input_points = 0;  // cloud points given to the piece's fit
  SvrParameters params;           // its coarse level's
  std::size_t levels = 0;
  Eigen::Index support_vectors = 0;
  double total_time_s = 0.0;
  double work = 0.0;           // its search, final and fine work
  ValidationError validation;  // on its own held-out points
};

struct FitStatistics {
  double fit_time_s = 0.0;    // final libsvm fit
  double total_time_s = 0.0;  // including the auto search
  double work_budget = 0.0;   // auto: time_budget_s x kReferenceWorkPerSecond
  double search_work = 0.0;   // work of the search fits
  double final_work = 0.0;    // work of the final (coarse) fit
  double fine_work = 0.0;     // work of the fine-level fits
  long long final_iterations = 0;
  Eigen::Index input_points = 0;
  Eigen::Index surface_points = 0;
  Eigen::Index shell_points = 0;
  Eigen::Index training_samples = 0;
  Eigen::Index support_vectors = 0;                 // all levels
  Eigen::Index relabelled = 0;                      // offset samples relabelled near creases (auto)
  Eigen::Index crease_points = 0;                   // surface points the chosen fine level was fitted on
  CloudScale scale;                                 // noise, spacing, extent of the input
  ValidationError validation;                       // of the final field
  std::vector<FitCandidate> candidates;             // auto: every candidate tried, in order (a split fit: the face's)
  SplitOutcome split_outcome = SplitOutcome::kOff;  // auto with split_pieces: what the split did
  ValidationError one_piece_validation;             // both on the one-piece fit's held-out points
  ValidationError pieced_validation;
  Eigen::Index split_relabelled = 0;  // steep-normal points given to the face
  Eigen::Index split_dropped = 0;     // points of sides too small to fit (not in any piece)
};

struct FieldFit {
  DistanceField field;
  SvrParameters params;                    // the coarse (first) level's
  std::vector<SvrParameters> fine_params;  // the fine levels' (auto), in field.levels() order after the first
  std::vector<double> offsets;             // [m]
  std::vector<double> shell_heights;       // [m]
  FitStatistics stats;
  nlohmann::json options;  // the resolved options, for the model file: ToJson(FitOptions, ResolvedFitValues)
  // auto with split_pieces: every fit made (the one-piece fit first, then the face and the
  // sides, in the order of field.gated_pieces()); empty otherwise.
  std::vector<PieceSummary> pieces;
};

/// Fits a distance field to surface points with outward normals. `what` names the input
/// in error messages. @throws InputError (too few points, identical points, NaN, bad options).
FieldFit FitDistanceField(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what = "cloud");

}  // namespace glide
