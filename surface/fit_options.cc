// The options of a distance-field fit: validation and record.

#include "surface/fit_options.h"

#include <fmt/format.h>

#include <cmath>

#include "io/error.h"

namespace glide {

FieldPreset ParseFieldPreset(const std::string& text) {
  if (text == "auto") return FieldPreset::kAuto;
  if (text == "paper") return FieldPreset::kPaper;
  throw InputError(fmt::format("--preset '{}': expected 'auto' or 'paper'", text));
}

const char* ToString(FieldPreset preset) { return preset == FieldPreset::kAuto ? "auto" : "paper"; }

void FitOptions::Validate() const {
  if (!(std::isfinite(time_budget_s) && time_budget_s > 0.0)) {
    throw InputError(fmt::format("--time-budget {} s; expected a positive number", time_budget_s));
  }
  if (max_points < 20) throw InputError(fmt::format("--max-points {}; expected at least 20", max_points));
  const auto positive_below = [](const char* option, double value, double limit, const char* unit) {
    if (!(std::isfinite(value) && value > 0.0 && value < limit)) {
      throw InputError(fmt::format("{} {}{}; expected 0 < {} < {}", option, value, unit, option + 2, limit));
    }
  };
  if (sigma) positive_below("--sigma", *sigma, 10.0, " m");
  if (fine_sigma) positive_below("--fine-sigma", *fine_sigma, 10.0, " m");
  if (C && !(std::isfinite(*C) && *C > 0.0)) throw InputError(fmt::format("--C {}; expected C > 0", *C));
  if (epsilon && !(std::isfinite(*epsilon) && *epsilon >= 0.0 && *epsilon < 1.0)) {
    throw InputError(fmt::format("--epsilon {} m; expected 0 <= epsilon < 1", *epsilon));
  }
  for (double d : offsets) positive_below("--offset", d, 1.0, " m");
  if (shell_heights) {
    for (double h : *shell_heights) positive_below("--shell", h, 1.0, " m");
  }
  if (!(std::isfinite(min_gradient_norm) && min_gradient_norm >= 0.0)) {
    throw InputError(fmt::format("--min-gradient-norm {}; expected a number >= 0", min_gradient_norm));
  }
  if (!(std::isfinite(solver_tolerance) && solver_tolerance > 0.0)) {
    throw InputError(fmt::format("solver tolerance {}; expected > 0", solver_tolerance));
  }
  if (fine_sigma && (preset != FieldPreset::kAuto || !fine_levels)) {
    throw InputError("--fine-sigma: a fine level needs --preset auto (and no --single-level)");
  }
}

void ValidateFitOptions(const FitOptions& options) { options.Validate(); }

nlohmann::json FitOptions::ToJson() const {
  const auto optional = [](const auto& value) { return value ? nlohmann::json(*value) : nlohmann::json(nullptr); };
  return {{"preset", ToString(preset)},
          {"sigma_m", optional(sigma)},
          {"C", optional(C)},
          {"epsilon_m", optional(epsilon)},
          {"fine_levels", fine_levels},
          {"fine_sigma_m", optional(fine_sigma)},
          {"split_pieces", split_pieces},
          {"offsets_m", offsets},
          {"shell_heights_m", optional(shell_heights)},
          {"time_budget_s", time_budget_s},
          {"max_points", max_points},
          {"seed", seed},
          {"min_gradient_norm", min_gradient_norm},
          {"solver_tolerance", solver_tolerance}};
}

nlohmann::json ToJson(const FitOptions& options, const ResolvedFitValues& resolved) {
  const bool automatic = options.preset == FieldPreset::kAuto;
  const auto level = [](const SvrParameters& p) {
    return nlohmann::json{{"sigma_m", p.sigma}, {"C", p.C}, {"epsilon_m", p.epsilon}};
  };
  nlohmann::json levels = nlohmann::json::array();
  levels.push_back(level(resolved.coarse));
  for (const SvrParameters& p : resolved.fine) levels.push_back(level(p));
  // (An nlohmann::json object sorts its keys: the model file lists them alphabetically.)
  nlohmann::json j = options.ToJson();  // the rest as given
  // What the fit resolved.
  j["sigma_m"] = resolved.coarse.sigma;
  j["C"] = resolved.coarse.C;
  j["epsilon_m"] = resolved.coarse.epsilon;
  j["levels"] = std::move(levels);
  j["offsets_m"] = resolved.offsets;
  j["shell_heights_m"] = resolved.shell_heights;
  // The switches as they took effect.
  j["consistent_offset_labels"] = automatic;
  j["fine_levels"] = automatic && options.fine_levels;
  j["split_pieces"] = automatic && options.split_pieces;
  j["work_budget"] = options.time_budget_s * kReferenceWorkPerSecond;
  return j;
}

}  // namespace glide
