#pragma once
// glide's distance-field model file (docs/model-format.md): one JSON document, format
// "glide-distance-field" version 4, holding the kernel, the levels (each its sigma, b,
// support vectors and coefficients), the gated pieces (each its levels and gate box), units
// and frame, the domain box, the observed space (surface/observed_space.h), the training
// options, the fit statistics and the provenance. Version 1 (one level), 2 (one piece) and
// 3 (no observed space: the domain box is trusted) files still load.
// The format is recognised by content, not by file name.

#include <filesystem>

#include <nlohmann/json.hpp>

#include "surface/distance_field.h"
#include "surface/svr_fit.h"

namespace glide {

inline constexpr const char* kFieldModelFormat = "glide-distance-field";
inline constexpr int kFieldModelVersion = 4;  // written; versions 1 to 4 are read

/// The model document of a fit (provenance included).
nlohmann::json FieldModelJson(const FieldFit& fit);

/// The document without its support vectors and coefficients (what reports keep).
nlohmann::json FieldModelMetadata(nlohmann::json document);

/// Writes the model atomically. @throws Error when the file cannot be written.
void WriteFieldModel(const std::filesystem::path& path, const FieldFit& fit);

/// A loaded model: the field plus the document's metadata (options, statistics, provenance).
struct FieldModel {
  DistanceField field;
  nlohmann::json metadata;  // the whole document minus the support vectors and coefficients
};

/// Parses and validates a model document; `what` names it in messages.
/// @throws InputError (not a glide model, wrong version, wrong sizes, non-finite numbers).
FieldModel ParseFieldModel(const nlohmann::json& document, const std::string& what);

/// Reads a model file. @throws InputError naming the file.
FieldModel ReadFieldModel(const std::filesystem::path& path);

/// The radius of the tool whose contacts the model was fitted to (its training.tool_radius_m)
/// [m]: 0 for a depth capture, or when the model does not record one.
/// @throws InputError naming `what` when it is recorded but not a finite number >= 0.
double ModelToolRadius(const FieldModel& model, const std::string& what);

}  // namespace glide
