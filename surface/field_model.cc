// The distance-field model file (docs/model-format.md).

#include "surface/field_model.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <string>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/error.h"
#include "io/version.h"

namespace glide {
namespace {

nlohmann::json Vector(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json ValidationJson(const ValidationError& v) {
  return {{"rms_m", v.rms_m},
          {"max_abs_m", v.max_abs_m},
          {"normal_p95_deg", v.normal_p95_deg},
          {"normal_rms_deg", v.normal_rms_deg},
          {"trusted_fraction", v.trusted_fraction},
          {"probes", v.probes}};
}

const nlohmann::json& Member(const nlohmann::json& object, const char* key, const std::string& what) {
  if (!object.is_object() || !object.contains(key)) {
    throw InputError(fmt::format("{}: missing key '{}' in the distance-field model", what, key));
  }
  return object.at(key);
}

double Number(const nlohmann::json& value, const std::string& name, const std::string& what) {
  if (!value.is_number()) {
    throw InputError(fmt::format("{}: {} is {}; expected a finite number", what, name,
                                 value.is_null() ? std::string("null (NaN or infinity when written)") : value.dump()));
  }
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw InputError(fmt::format("{}: {} is not finite; expected a finite number", what, name));
  return x;
}

Eigen::Vector3d Vector3(const nlohmann::json& value, const std::string& name, const std::string& what) {
  if (!value.is_array() || value.size() != 3) {
    throw InputError(fmt::format("{}: {} must be an array of 3 numbers", what, name));
  }
  return {Number(value[0], name + "[0]", what), Number(value[1], name + "[1]", what),
          Number(value[2], name + "[2]", what)};
}

}  // namespace

nlohmann::json FieldModelJson(const FieldFit& fit) {
  const DistanceField& f = fit.field;
  const TrustedRegion& r = f.trusted_region();
  nlohmann::json rows = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rows.push_back(r.R_base_box(i, j));
  }
  nlohmann::json candidates = nlohmann::json::array();
  for (const FitCandidate& c : fit.stats.candidates) {
    candidates.push_back({{"sigma_m", c.params.sigma},
                          {"C", c.params.C},
                          {"epsilon_m", c.params.epsilon},
                          {"offsets_m", c.offsets},
                          {"surface_points", c.surface_points},
                          {"training_samples", c.training_samples},
                          {"support_vectors", c.support_vectors},
                          {"fit_time_s", c.fit_time_s},
                          {"iterations", c.iterations},
                          {"work", c.work},
                          {"score", c.score},
                          {"validation", ValidationJson(c.validation)}});
  }
  nlohmann::json doc;
  doc["format"] = kFieldModelFormat;
  doc["format_version"] = kFieldModelVersion;
  doc["units"] = "m";
  doc["frame"] = "base";
  doc["kernel"] = {{"type", "gaussian"},
                   {"formula", "Gamma(x) = sum_i a_i exp(-lambda |x - x_i|^2) + b, lambda = 1 / (2 sigma^2)"},
                   {"sigma_m", f.sigma()},
                   {"lambda_per_m2", f.lambda()}};
  doc["b_m"] = f.b();
  doc["support_vector_count"] = f.size();
  doc["trusted_region"] = {{"R_base_box_row_major", rows},
                           {"center_m", Vector(r.center)},
                           {"half_extent_m", Vector(r.half_extent)},
                           {"min_gradient_norm", r.min_gradient_norm}};
  doc["training"] = fit.options;
  doc["fit"] = {{"fit_time_s", fit.stats.fit_time_s},
                {"total_time_s", fit.stats.total_time_s},
                {"work_budget", fit.stats.work_budget},
                {"search_work", fit.stats.search_work},
                {"final_work", fit.stats.final_work},
                {"final_iterations", fit.stats.final_iterations},
                {"input_points", fit.stats.input_points},
                {"surface_points", fit.stats.surface_points},
                {"shell_points", fit.stats.shell_points},
                {"training_samples", fit.stats.training_samples},
                {"support_vectors", fit.stats.support_vectors},
                {"noise_estimate_m", fit.stats.scale.noise},
                {"spacing_m", fit.stats.scale.spacing},
                {"extent_m", fit.stats.scale.extent},
                {"validation", ValidationJson(fit.stats.validation)},
                {"candidates", candidates}};
  doc["provenance"] = Provenance(fit.options, {{"seed", fit.options.value("seed", 0ULL)}});
  nlohmann::json sv = nlohmann::json::array();
  for (Eigen::Index i = 0; i < f.size(); ++i) sv.push_back(Vector(f.support_vectors().col(i)));
  doc["support_vectors_m"] = std::move(sv);
  doc["coefficients"] = std::vector<double>(f.coefficients().data(), f.coefficients().data() + f.size());
  return doc;
}

void WriteFieldModel(const std::filesystem::path& path, const FieldFit& fit) {
  const nlohmann::json doc = FieldModelJson(fit);
  // nlohmann writes doubles with round-trip precision (17 significant digits).
  WriteFileAtomically(path, [&](std::ostream& out) { out << doc.dump(1) << '\n'; });
}

FieldModel ParseFieldModel(const nlohmann::json& doc, const std::string& what) {
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kFieldModelFormat) {
    throw InputError(fmt::format("{}: not a glide distance-field model (expected \"format\": \"{}\")", what,
                                 kFieldModelFormat));
  }
  const nlohmann::json& version = Member(doc, "format_version", what);
  if (!version.is_number_integer() || version.get<long long>() != kFieldModelVersion) {
    throw InputError(fmt::format("{}: model format version {}; this glide reads version {}", what, version.dump(),
                                 kFieldModelVersion));
  }
  if (Member(doc, "units", what) != "m" || Member(doc, "frame", what) != "base") {
    throw InputError(fmt::format("{}: expected units \"m\" and frame \"base\"", what));
  }
  const nlohmann::json& kernel = Member(doc, "kernel", what);
  if (Member(kernel, "type", what) != "gaussian") {
    throw InputError(fmt::format("{}: kernel type {}; expected \"gaussian\"", what, kernel.at("type").dump()));
  }
  const double sigma = Number(Member(kernel, "sigma_m", what), "kernel.sigma_m", what);
  if (!(sigma > 0.0)) throw InputError(fmt::format("{}: kernel.sigma_m = {}; expected > 0", what, sigma));
  const double b = Number(Member(doc, "b_m", what), "b_m", what);
  const nlohmann::json& count_json = Member(doc, "support_vector_count", what);
  if (!count_json.is_number_integer() || count_json.get<long long>() < 0) {
    throw InputError(fmt::format("{}: support_vector_count must be a non-negative integer", what));
  }
  const auto count = count_json.get<long long>();
  const nlohmann::json& sv = Member(doc, "support_vectors_m", what);
  const nlohmann::json& coef = Member(doc, "coefficients", what);
  if (!sv.is_array() || static_cast<long long>(sv.size()) != count) {
    throw InputError(fmt::format("{}: support_vector_count is {} but support_vectors_m has {} entries", what, count,
                                 sv.is_array() ? sv.size() : 0));
  }
  if (!coef.is_array() || static_cast<long long>(coef.size()) != count) {
    throw InputError(fmt::format("{}: support_vector_count is {} but coefficients has {} entries", what, count,
                                 coef.is_array() ? coef.size() : 0));
  }
  Eigen::Matrix3Xd points(3, count);
  Eigen::VectorXd a(count);
  for (long long i = 0; i < count; ++i) {
    points.col(i) = Vector3(sv[static_cast<std::size_t>(i)], fmt::format("support_vectors_m[{}]", i), what);
    a[i] = Number(coef[static_cast<std::size_t>(i)], fmt::format("coefficients[{}]", i), what);
  }
  const nlohmann::json& region_json = Member(doc, "trusted_region", what);
  TrustedRegion region;
  const nlohmann::json& rows = Member(region_json, "R_base_box_row_major", what);
  if (!rows.is_array() || rows.size() != 9) {
    throw InputError(fmt::format("{}: trusted_region.R_base_box_row_major must hold 9 numbers", what));
  }
  for (int i = 0; i < 9; ++i) region.R_base_box(i / 3, i % 3) = Number(rows[static_cast<std::size_t>(i)], "R_base_box", what);
  region.center = Vector3(Member(region_json, "center_m", what), "trusted_region.center_m", what);
  region.half_extent = Vector3(Member(region_json, "half_extent_m", what), "trusted_region.half_extent_m", what);
  region.min_gradient_norm =
      Number(Member(region_json, "min_gradient_norm", what), "trusted_region.min_gradient_norm", what);

  FieldModel model;
  try {
    model.field = DistanceField(std::move(points), std::move(a), sigma, b, region);
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", what, e.what()));
  }
  model.metadata = doc;
  model.metadata.erase("support_vectors_m");
  model.metadata.erase("coefficients");
  return model;
}

FieldModel ReadFieldModel(const std::filesystem::path& path) {
  const std::string what = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the model file", what));
  std::stringstream buffer;
  buffer << in.rdbuf();
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(buffer.str());
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for a number too large for a double (1e400).
    throw InputError(fmt::format("{}: not a glide distance-field model (not valid JSON: {})", what, e.what()));
  }
  return ParseFieldModel(doc, what);
}

}  // namespace glide
