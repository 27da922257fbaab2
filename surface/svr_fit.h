#pragma once
// Fitting the distance field: epsilon-SVR with a Gaussian kernel through libsvm
// (docs/method.md section 1), presets `paper` and `auto`.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "io/geometry.h"
#include "surface/distance_field.h"
#include "surface/training_set.h"

struct svm_model;  // libsvm

namespace glide {

enum class FieldPreset {
  kAuto,   // sigma, C, epsilon, offsets chosen from the data by held-out validation
  kPaper,  // the paper's C = 100, epsilon = 0.01 m, sigma = 0.2 m; offsets +/-2 and +/-5 cm (ours)
};

/// Parses "auto" / "paper". @throws InputError otherwise.
FieldPreset ParseFieldPreset(const std::string& text);
const char* ToString(FieldPreset preset);

struct SvrParameters {
  double sigma = 0.2;     // [m] Gaussian kernel width; lambda = 1 / (2 sigma^2)
  double C = 100.0;       // [-] penalty
  double epsilon = 0.01;  // [m] half-width of the insensitive tube
};

/// Every option of `glide fit`. Unset optionals take the preset's value.
struct FitOptions {
  FieldPreset preset = FieldPreset::kAuto;
  std::optional<double> sigma;             // [m]
  std::optional<double> C;                 // [-]
  std::optional<double> epsilon;           // [m]
  // auto: add a fine level fitted to the coarse level's residual near creases, if validation
  // says it helps (docs/method.md, "Multi-scale field"); sigma, C and epsilon above are the
  // coarse level's. paper: always one level.
  bool fine_levels = true;
  std::optional<double> fine_sigma;        // [m] auto: the fine level's sigma (unset: searched)
  // auto: split the cloud by its normals into the face and the wall sides it saw, fit each
  // piece, join them by a max (docs/method.md, "Pieced field"), and keep that if held-out
  // validation prefers it to one piece. Off (--one-piece): one field for the whole cloud.
  // paper: always one piece.
  bool split_pieces = true;
  std::vector<double> offsets;             // [m] empty: the preset's
  std::optional<std::vector<double>> shell_heights;  // [m] unset: {0.03, 0.06, 0.10}
  // [s] auto: nominal time for search + final fit, converted into a deterministic work
  // budget (libsvm solver iterations x training samples) at kReferenceWorkPerSecond; the
  // clock never decides anything, so the same input and options give the same model.
  double time_budget_s = 10.0;
  int max_points = 1500;                   // surface points trained on at most (voxel subsample)
  std::uint64_t seed = 1;
  double min_gradient_norm = 0.05;         // [m/m] below: kWeakGradient
  double solver_tolerance = 1e-3;          // libsvm's stopping tolerance (its -e)
};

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

/// Work units per nominal second of --time-budget: libsvm solver iterations x training
/// samples per second, measured on the reference machine (2-core AMD EPYC VM, one core).
inline constexpr double kReferenceWorkPerSecond = 5.0e7;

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
  double score = 0.0;        // validation score (lower is better; see Validate)
  ValidationError validation;
};

/// One piece of a split fit (auto, docs/method.md "Pieced field").
struct PieceSummary {
  std::string name;                 // "one piece", "face", "side 1", ...
  Eigen::Index input_points = 0;    // cloud points given to the piece's fit
  SvrParameters params;             // its coarse level's
  std::size_t levels = 0;
  Eigen::Index support_vectors = 0;
  double total_time_s = 0.0;
  double work = 0.0;                // its search, final and fine work
  ValidationError validation;       // on its own held-out points
};

struct FitStatistics {
  double fit_time_s = 0.0;     // final libsvm fit
  double total_time_s = 0.0;   // including the auto search
  double work_budget = 0.0;    // auto: time_budget_s x kReferenceWorkPerSecond
  double search_work = 0.0;    // work of the search fits
  double final_work = 0.0;     // work of the final (coarse) fit
  double fine_work = 0.0;      // work of the fine-level fits
  long long final_iterations = 0;
  Eigen::Index input_points = 0;
  Eigen::Index surface_points = 0;
  Eigen::Index shell_points = 0;
  Eigen::Index training_samples = 0;
  Eigen::Index support_vectors = 0;  // all levels
  Eigen::Index relabelled = 0;       // offset samples relabelled near creases (auto)
  Eigen::Index crease_points = 0;    // surface points the chosen fine level was fitted on
  CloudScale scale;            // noise, spacing, extent of the input
  ValidationError validation;  // of the final field
  std::vector<FitCandidate> candidates;  // auto: every candidate tried, in order (a split fit: the face's)
  // auto with split_pieces: what the split did. split_outcome: "kept", or why one piece was
  // kept ("no wall side", "concave crease", "validation prefers one piece", "off").
  std::string split_outcome = "off";
  ValidationError one_piece_validation;  // both on the one-piece fit's held-out points
  ValidationError pieced_validation;
  Eigen::Index split_relabelled = 0;     // steep-normal points given to the face
  Eigen::Index split_dropped = 0;        // points of sides too small to fit (not in any piece)
};

struct FieldFit {
  DistanceField field;
  SvrParameters params;                  // the coarse (first) level's
  std::vector<SvrParameters> fine_params;  // the fine levels' (auto), in field.levels() order after the first
  std::vector<double> offsets;        // [m]
  std::vector<double> shell_heights;  // [m]
  FitStatistics stats;
  nlohmann::json options;  // the resolved options, for the model file
  // auto with split_pieces: every fit made (the one-piece fit first, then the face and the
  // sides, in the order of field.gated_pieces()); empty otherwise.
  std::vector<PieceSummary> pieces;
};

/// Checks every option on its own, before any point is looked at; the messages name the
/// `glide fit` options (--sigma, --C, --epsilon, --fine-sigma, --offset, --shell,
/// --time-budget, --max-points, --min-gradient-norm). @throws InputError.
void ValidateFitOptions(const FitOptions& options);

/// Fits a distance field to surface points with outward normals. `what` names the input
/// in error messages. @throws InputError (too few points, identical points, NaN, bad options).
FieldFit FitDistanceField(const SurfaceCloud& cloud, const FitOptions& options, const std::string& what = "cloud");

/// What one libsvm fit cost: solver iterations (parsed from libsvm's own report) and
/// work = iterations x training samples, a machine-independent measure of its time.
struct TrainCost {
  long long iterations = 0;
  double work = 0.0;
};

/// One libsvm epsilon-SVR fit on a training set. @throws InputError on bad parameters.
DistanceField TrainField(const TrainingSet& set, const SvrParameters& params, double solver_tolerance = 1e-3,
                         TrainCost* cost = nullptr);

/// The validation score auto minimises: mean squared distance error over (1 mm)^2 plus mean
/// squared normal angle over (5 deg)^2, each error in units of issue 4's target. Mean squares,
/// not percentiles: noise in the held-out points and normals adds the same constant to every
/// candidate's mean square, so it does not change their order.
double ValidationScore(const ValidationError& v);

/// Validation errors of `field` on the held-out points of `set`.
ValidationError Validate(const DistanceField& field, const TrainingSet& set);

namespace internal {
/// The level of a trained libsvm epsilon-SVR RBF model (Gamma = sum sv_coef K + b, b = -rho).
/// `sigma` must be the one the model was trained with (gamma = 1 / (2 sigma^2)).
FieldLevel LevelFromLibsvmModel(const struct svm_model& model, double sigma);
/// The one-level field of such a model.
DistanceField FieldFromLibsvmModel(const struct svm_model& model, double sigma, const TrustedRegion& region);

/// libsvm's svm_predict, on a model built from one level's support vectors, coefficients and
/// b (for tests and benchmarks). @throws InputError when the field has no such level.
class LibsvmModel {
 public:
  explicit LibsvmModel(const DistanceField& field, std::size_t level = 0);
  ~LibsvmModel();
  LibsvmModel(const LibsvmModel&) = delete;
  LibsvmModel& operator=(const LibsvmModel&) = delete;
  [[nodiscard]] double Predict(const Eigen::Vector3d& x) const;

 private:
  struct Impl;
  Impl* impl_;
};
}  // namespace internal

}  // namespace glide
