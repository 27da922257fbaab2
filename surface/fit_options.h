#pragma once
// The options of a distance-field fit (`glide fit`): the presets, every option with its
// validation, and the options as the model file records them.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "surface/svm_adapter.h"

namespace glide {

enum class FieldPreset {
  kAuto,   // sigma, C, epsilon, offsets chosen from the data by held-out validation
  kPaper,  // the paper's C = 100, epsilon = 0.01 m, sigma = 0.2 m; offsets +/-2 and +/-5 cm (ours)
};

/// Parses "auto" / "paper". @throws InputError otherwise.
FieldPreset ParseFieldPreset(const std::string& text);
const char* ToString(FieldPreset preset);

/// Work units per nominal second of --time-budget: libsvm solver iterations x training
/// samples per second, measured on the reference machine (2-core AMD EPYC VM, one core).
inline constexpr double kReferenceWorkPerSecond = 5.0e7;

/// Every option of `glide fit`. Unset optionals take the preset's value.
struct FitOptions {
  FieldPreset preset = FieldPreset::kAuto;
  std::optional<double> sigma;    // [m]
  std::optional<double> C;        // [-]
  std::optional<double> epsilon;  // [m]
  // auto: add a fine level fitted to the coarse level's residual near creases, if validation
  // says it helps (docs/method.md, "Multi-scale field"); sigma, C and epsilon above are the
  // coarse level's. paper: always one level.
  bool fine_levels = true;
  std::optional<double> fine_sigma;  // [m] auto: the fine level's sigma (unset: searched)
  // auto: split the cloud by its normals into the face and the wall sides it saw, fit each
  // piece, join them by a max (docs/method.md, "Pieced field"), and keep that if held-out
  // validation prefers it to one piece. Off (--one-piece): one field for the whole cloud.
  // paper: always one piece.
  bool split_pieces = true;
  std::vector<double> offsets;                       // [m] empty: the preset's
  std::optional<std::vector<double>> shell_heights;  // [m] unset: {0.03, 0.06, 0.10}
  // [s] auto: nominal time for search + final fit, converted into a deterministic work
  // budget (libsvm solver iterations x training samples) at kReferenceWorkPerSecond; the
  // clock never decides anything, so the same input and options give the same model.
  double time_budget_s = 10.0;
  int max_points = 1500;  // surface points trained on at most (voxel subsample)
  std::uint64_t seed = 1;
  double min_gradient_norm = 0.05;  // [m/m] below: kWeakGradient
  double solver_tolerance = 1e-3;   // libsvm's stopping tolerance (its -e)

  /// Checks every option on its own, before any point is looked at; the messages name the
  /// `glide fit` options (--sigma, --C, --epsilon, --fine-sigma, --offset, --shell,
  /// --time-budget, --max-points, --min-gradient-norm). @throws InputError.
  void Validate() const;
  /// Every field as given, under the model file's names: `preset`, `sigma_m`, `C`,
  /// `epsilon_m`, `fine_levels`, `fine_sigma_m`, `split_pieces`, `offsets_m`,
  /// `shell_heights_m`, `time_budget_s`, `max_points`, `seed`, `min_gradient_norm`,
  /// `solver_tolerance` (an unset optional is null). The record of a run's options; a model
  /// file records them as the fit resolved them (ToJson below).
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// options.Validate(). @throws InputError.
void ValidateFitOptions(const FitOptions& options);

/// What a fit chose for the values its options leave to it.
struct ResolvedFitValues {
  SvrParameters coarse;               // the first level's
  std::vector<SvrParameters> fine;    // the fine levels', in order
  std::vector<double> offsets;        // [m]
  std::vector<double> shell_heights;  // [m]
};

/// The options as the model file records them (its "training" object): options.ToJson()
/// with sigma, C, epsilon, offsets and shell heights as `resolved` chose them and the
/// preset-dependent switches as they took effect, plus the work budget, whether offset
/// samples were relabelled consistently, and each level's sigma, C and epsilon ("levels").
nlohmann::json ToJson(const FitOptions& options, const ResolvedFitValues& resolved);

}  // namespace glide
