// The distance-field model file (docs/model-format.md).

#include "surface/field_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <memory>
#include <optional>
#include <iomanip>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/version.h"
#include "surface/observed_space.h"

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

// An oriented box: rotation row-major, centre, half extents.
nlohmann::json BoxJson(const TrustedRegion& r) {
  nlohmann::json rows = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rows.push_back(r.R_base_box(i, j));
  }
  return {{"R_base_box_row_major", rows}, {"center_m", Vector(r.center)}, {"half_extent_m", Vector(r.half_extent)}};
}

nlohmann::json LevelsJson(const std::vector<FieldLevel>& field_levels) {
  nlohmann::json levels = nlohmann::json::array();
  for (const FieldLevel& level : field_levels) {
    nlohmann::json sv = nlohmann::json::array();
    for (Eigen::Index i = 0; i < level.support_vectors.cols(); ++i) sv.push_back(Vector(level.support_vectors.col(i)));
    const auto n = static_cast<std::size_t>(level.coefficients.size());
    levels.push_back({{"sigma_m", level.sigma},
                      {"lambda_per_m2", 1.0 / (2.0 * level.sigma * level.sigma)},
                      {"b_m", level.b},
                      {"support_vector_count", level.coefficients.size()},
                      {"support_vectors_m", std::move(sv)},
                      {"coefficients", std::vector<double>(level.coefficients.data(), level.coefficients.data() + n)}});
  }
  return levels;
}

// Version 4's observed space: the grid and its labels run-length encoded, [label, count, ...]
// in voxel order (x fastest), and the camera of a depth capture (docs/model-format.md).

nlohmann::json CameraJson(const ObservingCamera& camera) {
  const CameraIntrinsics& c = camera.camera;
  nlohmann::json T = nlohmann::json::array();
  const Eigen::Matrix4d m = camera.T_base_camera.matrix();
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) T.push_back(m(i, j));
  }
  nlohmann::json doc = {{"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx},
                        {"cy", c.cy},       {"T_base_camera", T}};
  if (c.distortion) doc["distortion"] = *c.distortion;
  return doc;
}

nlohmann::json ObservedSpaceJson(const ObservedSpace& space) {
  nlohmann::json runs = nlohmann::json::array();
  const std::vector<std::uint8_t>& labels = space.labels();
  for (std::size_t i = 0; i < labels.size();) {
    std::size_t j = i;
    while (j < labels.size() && labels[j] == labels[i]) ++j;
    runs.push_back(labels[i]);
    runs.push_back(j - i);
    i = j;
  }
  nlohmann::json doc = {{"voxel_m", space.voxel()},
                        {"origin_m", Vector(space.origin())},
                        {"dims", {space.dims().x(), space.dims().y(), space.dims().z()}},
                        {"labels", "bit 0 trusted, bit 1 free, bit 2 seen surface; run-length encoded [label, count, ...], x fastest"},
                        {"runs", std::move(runs)},
                        {"camera", nullptr}};
  // "camera": the first (a single-view capture's only) camera; "cameras": every view's, when
  // there are several.
  if (space.camera()) doc["camera"] = CameraJson(*space.camera());
  if (space.cameras().size() > 1) {
    nlohmann::json all = nlohmann::json::array();
    for (const ObservingCamera& c : space.cameras()) all.push_back(CameraJson(c));
    doc["cameras"] = std::move(all);
  }
  return doc;
}

}  // namespace

nlohmann::json FieldModelJson(const FieldFit& fit) {
  const DistanceField& f = fit.field;
  const TrustedRegion& r = f.trusted_region();
  nlohmann::json candidates = nlohmann::json::array();
  for (const FitCandidate& c : fit.stats.candidates) {
    candidates.push_back({{"level", c.level},
                          {"sigma_m", c.params.sigma},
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
  nlohmann::json pieces = nlohmann::json::array();
  for (const PieceSummary& p : fit.pieces) {
    pieces.push_back({{"name", p.name},
                      {"input_points", p.input_points},
                      {"sigma_m", p.params.sigma},
                      {"C", p.params.C},
                      {"epsilon_m", p.params.epsilon},
                      {"levels", p.levels},
                      {"support_vectors", p.support_vectors},
                      {"total_time_s", p.total_time_s},
                      {"work", p.work},
                      {"validation", ValidationJson(p.validation)}});
  }
  std::vector<Eigen::Index> level_counts;
  for (const FieldLevel& level : f.levels()) level_counts.push_back(level.coefficients.size());
  nlohmann::json doc;
  doc["format"] = kFieldModelFormat;
  doc["format_version"] = kFieldModelVersion;
  doc["units"] = "m";
  doc["frame"] = "base";
  doc["kernel"] = {{"type", "gaussian"},
                   {"formula",
                    "Gamma(x) = sum_l [ sum_i a_li exp(-lambda_l |x - x_li|^2) + b_l ], lambda_l = 1 / (2 sigma_l^2)"}};
  doc["level_count"] = f.level_count();  // piece 0's
  doc["support_vector_count"] = f.size();
  doc["trusted_region"] = BoxJson(r);
  doc["trusted_region"]["min_gradient_norm"] = r.min_gradient_norm;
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
                {"level_support_vectors", level_counts},
                {"fine_work", fit.stats.fine_work},
                {"relabelled_offset_samples", fit.stats.relabelled},
                {"crease_points", fit.stats.crease_points},
                {"noise_estimate_m", fit.stats.scale.noise},
                {"spacing_m", fit.stats.scale.spacing},
                {"extent_m", fit.stats.scale.extent},
                {"validation", ValidationJson(fit.stats.validation)},
                {"candidates", candidates},
                {"split", {{"outcome", ToString(fit.stats.split_outcome)},
                           {"relabelled_points", fit.stats.split_relabelled},
                           {"dropped_points", fit.stats.split_dropped},
                           {"one_piece_validation", ValidationJson(fit.stats.one_piece_validation)},
                           {"pieced_validation", ValidationJson(fit.stats.pieced_validation)},
                           {"fits", pieces}}}};
  doc["provenance"] = Provenance(fit.options, {{"seed", fit.options.value("seed", 0ULL)}});
  doc["levels"] = LevelsJson(f.levels());
  // Version 3: the gated pieces (docs/model-format.md, "Pieces").
  nlohmann::json gated = nlohmann::json::array();
  for (const DistanceField& piece : f.gated_pieces()) {
    gated.push_back({{"level_count", piece.level_count()},
                      {"support_vector_count", piece.size()},
                      {"gate", BoxJson(piece.trusted_region())},
                      {"levels", LevelsJson(piece.levels())}});
  }
  doc["piece_count"] = f.piece_count();
  doc["pieces"] = std::move(gated);
  // Version 4: what the data observed (null for a field without it).
  doc["observed_space"] = f.observed_space() ? ObservedSpaceJson(*f.observed_space()) : nlohmann::json(nullptr);
  return doc;
}

namespace {

// Drops the support vectors and coefficients of `object`'s "levels", if it has any.
void StripLevels(nlohmann::json& object) {
  if (!object.is_object() || !object.contains("levels") || !object.at("levels").is_array()) return;
  for (nlohmann::json& level : object.at("levels")) {
    if (!level.is_object()) continue;
    level.erase("support_vectors_m");
    level.erase("coefficients");
  }
}

}  // namespace

nlohmann::json FieldModelMetadata(nlohmann::json doc) {
  doc.erase("support_vectors_m");  // version 1
  doc.erase("coefficients");
  StripLevels(doc);
  if (doc.contains("pieces") && doc.at("pieces").is_array()) {
    for (nlohmann::json& piece : doc.at("pieces")) StripLevels(piece);
  }
  if (doc.contains("observed_space") && doc.at("observed_space").is_object()) doc.at("observed_space").erase("runs");
  return doc;
}

void WriteFieldModel(const std::filesystem::path& path, const FieldFit& fit) {
  const nlohmann::json doc = FieldModelJson(fit);
  // nlohmann writes doubles with round-trip precision (17 significant digits).
  WriteFileAtomically(path, [&](std::ostream& out) { out << doc.dump(1) << '\n'; });
}

namespace {

// One level: `object` holds sigma, b, the count, support vectors and coefficients under the
// given keys; `prefix` names where in the document (e.g. "levels[1].").
FieldLevel ParseLevel(const nlohmann::json& object, const nlohmann::json& sigma_json, const std::string& sigma_name,
                      const std::string& prefix, const std::string& what) {
  FieldLevel level;
  level.sigma = Number(sigma_json, prefix + sigma_name, what);
  if (!(level.sigma > 0.0)) throw InputError(fmt::format("{}: {}{} = {}; expected > 0", what, prefix, sigma_name, level.sigma));
  level.b = Number(Member(object, "b_m", what), prefix + "b_m", what);
  const nlohmann::json& count_json = Member(object, "support_vector_count", what);
  if (!count_json.is_number_integer() || count_json.get<long long>() < 0) {
    throw InputError(fmt::format("{}: {}support_vector_count must be a non-negative integer", what, prefix));
  }
  const auto count = count_json.get<long long>();
  const nlohmann::json& sv = Member(object, "support_vectors_m", what);
  const nlohmann::json& coef = Member(object, "coefficients", what);
  if (!sv.is_array() || static_cast<long long>(sv.size()) != count) {
    throw InputError(fmt::format("{}: {}support_vector_count is {} but {}support_vectors_m has {} entries", what, prefix,
                                 count, prefix, sv.is_array() ? sv.size() : 0));
  }
  if (!coef.is_array() || static_cast<long long>(coef.size()) != count) {
    throw InputError(fmt::format("{}: {}support_vector_count is {} but {}coefficients has {} entries", what, prefix,
                                 count, prefix, coef.is_array() ? coef.size() : 0));
  }
  level.support_vectors.resize(3, count);
  level.coefficients.resize(count);
  for (long long i = 0; i < count; ++i) {
    level.support_vectors.col(i) =
        Vector3(sv[static_cast<std::size_t>(i)], fmt::format("{}support_vectors_m[{}]", prefix, i), what);
    level.coefficients[i] =
        Number(coef[static_cast<std::size_t>(i)], fmt::format("{}coefficients[{}]", prefix, i), what);
  }
  return level;
}

// A list of levels under `object`'s "levels" and "level_count"; `prefix` names where
// ("" or "pieces[0]."). Adds the levels' support vectors to `total`.
std::vector<FieldLevel> ParseLevels(const nlohmann::json& object, const std::string& prefix, long long& total,
                                    const std::string& what) {
  const nlohmann::json& list = Member(object, "levels", what);
  if (!list.is_array() || list.empty()) {
    throw InputError(fmt::format("{}: {}levels must be a non-empty array of field levels", what, prefix));
  }
  const nlohmann::json& level_count = Member(object, "level_count", what);
  if (!level_count.is_number_integer() || level_count.get<long long>() != static_cast<long long>(list.size())) {
    throw InputError(fmt::format("{}: {}level_count is {} but {}levels has {} entries", what, prefix,
                                 level_count.dump(), prefix, list.size()));
  }
  std::vector<FieldLevel> levels;
  for (std::size_t l = 0; l < list.size(); ++l) {
    const std::string level_prefix = fmt::format("{}levels[{}].", prefix, l);
    if (!list[l].is_object()) {
      throw InputError(fmt::format("{}: {} is not an object", what, level_prefix.substr(0, level_prefix.size() - 1)));
    }
    levels.push_back(ParseLevel(list[l], Member(list[l], "sigma_m", what), "sigma_m", level_prefix, what));
    total += levels.back().coefficients.size();
  }
  return levels;
}

// An oriented box (rotation, centre, half extents) under `object`; `prefix` names it.
TrustedRegion ParseBox(const nlohmann::json& object, const std::string& prefix, const std::string& what) {
  TrustedRegion box;
  const nlohmann::json& rows = Member(object, "R_base_box_row_major", what);
  if (!rows.is_array() || rows.size() != 9) {
    throw InputError(fmt::format("{}: {}R_base_box_row_major must hold 9 numbers", what, prefix));
  }
  for (int i = 0; i < 9; ++i) {
    box.R_base_box(i / 3, i % 3) =
        Number(rows[static_cast<std::size_t>(i)], fmt::format("{}R_base_box_row_major[{}]", prefix, i), what);
  }
  box.center = Vector3(Member(object, "center_m", what), prefix + "center_m", what);
  box.half_extent = Vector3(Member(object, "half_extent_m", what), prefix + "half_extent_m", what);
  for (int c = 0; c < 3; ++c) {
    if (box.half_extent[c] < 0.0) {
      throw InputError(fmt::format("{}: {}half_extent_m[{}] = {}; expected >= 0", what, prefix, c, box.half_extent[c]));
    }
  }
  if ((box.R_base_box.transpose() * box.R_base_box - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6) {
    throw InputError(fmt::format("{}: {}R_base_box_row_major is not an orthonormal rotation", what, prefix));
  }
  return box;
}

int Integer(const nlohmann::json& value, const std::string& name, long long lo, long long hi, const std::string& what) {
  if (!value.is_number_integer() || value.get<long long>() < lo || value.get<long long>() > hi) {
    throw InputError(fmt::format("{}: {} is {}; expected an integer in [{}, {}]", what, name, value.dump(), lo, hi));
  }
  return static_cast<int>(value.get<long long>());
}

// One camera of observed_space ("camera", or an element of "cameras").
ObservingCamera ReadCamera(const nlohmann::json& camera_json, const std::string& what) {
  ObservingCamera c;
  c.camera.width = Integer(Member(camera_json, "width", what), "observed_space.camera.width", 1, 1 << 16, what);
  c.camera.height = Integer(Member(camera_json, "height", what), "observed_space.camera.height", 1, 1 << 16, what);
  c.camera.fx = Number(Member(camera_json, "fx", what), "observed_space.camera.fx", what);
  c.camera.fy = Number(Member(camera_json, "fy", what), "observed_space.camera.fy", what);
  c.camera.cx = Number(Member(camera_json, "cx", what), "observed_space.camera.cx", what);
  c.camera.cy = Number(Member(camera_json, "cy", what), "observed_space.camera.cy", what);
  if (camera_json.contains("distortion")) {
    const nlohmann::json& d = camera_json.at("distortion");
    if (!d.is_array() || d.size() != 5) {
      throw InputError(fmt::format("{}: observed_space.camera.distortion must hold 5 numbers", what));
    }
    std::array<double, 5> k{};
    for (std::size_t i = 0; i < 5; ++i) k[i] = Number(d[i], fmt::format("observed_space.camera.distortion[{}]", i), what);
    c.camera.distortion = k;
  }
  const nlohmann::json& T = Member(camera_json, "T_base_camera", what);
  if (!T.is_array() || T.size() != 16) {
    throw InputError(fmt::format("{}: observed_space.camera.T_base_camera must hold 16 numbers", what));
  }
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) {
    m(i / 4, i % 4) = Number(T[static_cast<std::size_t>(i)], fmt::format("observed_space.camera.T_base_camera[{}]", i), what);
  }
  ValidateRigid(m, what + ": observed_space.camera.T_base_camera");
  c.T_base_camera = Eigen::Isometry3d(m);
  return c;
}

std::shared_ptr<const ObservedSpace> ParseObservedSpace(const nlohmann::json& object, const std::string& what) {
  const double voxel = Number(Member(object, "voxel_m", what), "observed_space.voxel_m", what);
  const Eigen::Vector3d origin = Vector3(Member(object, "origin_m", what), "observed_space.origin_m", what);
  const nlohmann::json& dims_json = Member(object, "dims", what);
  if (!dims_json.is_array() || dims_json.size() != 3) {
    throw InputError(fmt::format("{}: observed_space.dims must be 3 integers", what));
  }
  Eigen::Vector3i dims;
  for (int c = 0; c < 3; ++c) {
    dims[c] = Integer(dims_json[static_cast<std::size_t>(c)], fmt::format("observed_space.dims[{}]", c), 1, 1 << 20, what);
  }
  const long long total = static_cast<long long>(dims.x()) * dims.y() * dims.z();
  constexpr long long kMaxVoxels = 1LL << 28;  // 256 MB of labels: far past any grid glide writes
  if (total > kMaxVoxels) {
    throw InputError(fmt::format("{}: observed_space.dims give {} voxels; expected at most {}", what, total, kMaxVoxels));
  }
  const nlohmann::json& runs = Member(object, "runs", what);
  if (!runs.is_array() || runs.size() % 2 != 0) {
    throw InputError(fmt::format("{}: observed_space.runs must be an array of [label, count] pairs", what));
  }
  std::vector<std::uint8_t> labels;
  labels.reserve(static_cast<std::size_t>(total));
  for (std::size_t r = 0; r < runs.size(); r += 2) {
    const int label = Integer(runs[r], fmt::format("observed_space.runs[{}]", r), 0, 7, what);
    const long long left = total - static_cast<long long>(labels.size());
    const int count = Integer(runs[r + 1], fmt::format("observed_space.runs[{}]", r + 1), 1,
                              std::min<long long>(left, 1LL << 30), what);
    labels.insert(labels.end(), static_cast<std::size_t>(count), static_cast<std::uint8_t>(label));
  }
  if (static_cast<long long>(labels.size()) != total) {
    throw InputError(fmt::format("{}: observed_space.runs cover {} voxels; the grid has {}", what, labels.size(), total));
  }
  std::vector<ObservingCamera> cameras;
  if (object.contains("cameras")) {
    const nlohmann::json& all = object.at("cameras");
    if (!all.is_array() || all.empty()) {
      throw InputError(fmt::format("{}: observed_space.cameras must be a non-empty array", what));
    }
    for (const nlohmann::json& c : all) cameras.push_back(ReadCamera(c, what));
  } else if (const nlohmann::json& camera_json = Member(object, "camera", what); !camera_json.is_null()) {
    cameras.push_back(ReadCamera(camera_json, what));
  }
  try {
    return std::make_shared<const ObservedSpace>(origin, voxel, dims, std::move(labels), std::move(cameras));
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", what, e.what()));
  }
}

}  // namespace

FieldModel ParseFieldModel(const nlohmann::json& doc, const std::string& what) {
  if (!doc.is_object() || !doc.contains("format") || doc.at("format") != kFieldModelFormat) {
    throw InputError(fmt::format("{}: not a glide distance-field model (expected \"format\": \"{}\")", what,
                                 kFieldModelFormat));
  }
  const nlohmann::json& version_json = Member(doc, "format_version", what);
  const long long version = version_json.is_number_integer() ? version_json.get<long long>() : -1;
  if (version < 1 || version > kFieldModelVersion) {
    throw InputError(fmt::format("{}: model format version {}; this glide reads versions 1 to {}", what,
                                 version_json.dump(), kFieldModelVersion));
  }
  if (Member(doc, "units", what) != "m" || Member(doc, "frame", what) != "base") {
    throw InputError(fmt::format("{}: expected units \"m\" and frame \"base\"", what));
  }
  const nlohmann::json& kernel = Member(doc, "kernel", what);
  if (Member(kernel, "type", what) != "gaussian") {
    throw InputError(fmt::format("{}: kernel type {}; expected \"gaussian\"", what, kernel.at("type").dump()));
  }
  std::vector<FieldLevel> levels;
  std::vector<FieldPiece> pieces;
  if (version == 1) {
    // Version 1: one level, its numbers at the top of the document.
    levels.push_back(ParseLevel(doc, Member(kernel, "sigma_m", what), "kernel.sigma_m", "", what));
  } else {
    long long total = 0;
    levels = ParseLevels(doc, "", total, what);
    if (version >= 3) {
      const nlohmann::json& list = Member(doc, "pieces", what);
      if (!list.is_array()) throw InputError(fmt::format("{}: pieces must be an array of field pieces", what));
      const nlohmann::json& piece_count = Member(doc, "piece_count", what);
      if (!piece_count.is_number_integer() ||
          piece_count.get<long long>() != static_cast<long long>(list.size()) + 1) {
        throw InputError(fmt::format("{}: piece_count is {} but pieces has {} entries (expected 1 + their number)",
                                     what, piece_count.dump(), list.size()));
      }
      for (std::size_t k = 0; k < list.size(); ++k) {
        const std::string prefix = fmt::format("pieces[{}].", k);
        if (!list[k].is_object()) throw InputError(fmt::format("{}: pieces[{}] is not an object", what, k));
        long long piece_total = 0;
        FieldPiece piece;
        piece.levels = ParseLevels(list[k], prefix, piece_total, what);
        piece.gate = ParseBox(Member(list[k], "gate", what), prefix + "gate.", what);
        const nlohmann::json& count_json = Member(list[k], "support_vector_count", what);
        if (!count_json.is_number_integer() || count_json.get<long long>() != piece_total) {
          throw InputError(fmt::format("{}: {}support_vector_count is {} but its levels hold {} support vectors", what,
                                       prefix, count_json.dump(), piece_total));
        }
        total += piece_total;
        pieces.push_back(std::move(piece));
      }
    }
    const nlohmann::json& count_json = Member(doc, "support_vector_count", what);
    if (!count_json.is_number_integer() || count_json.get<long long>() != total) {
      throw InputError(fmt::format("{}: support_vector_count is {} but the {} hold {} support vectors", what,
                                   count_json.dump(), version >= 3 ? "pieces" : "levels", total));
    }
  }
  const nlohmann::json& region_json = Member(doc, "trusted_region", what);
  TrustedRegion region = ParseBox(region_json, "trusted_region.", what);
  region.min_gradient_norm =
      Number(Member(region_json, "min_gradient_norm", what), "trusted_region.min_gradient_norm", what);

  FieldModel model;
  try {
    model.field = DistanceField(std::move(levels), region, std::move(pieces));
  } catch (const InputError& e) {
    throw InputError(fmt::format("{}: {}", what, e.what()));
  }
  if (version >= 4) {
    const nlohmann::json& observed = Member(doc, "observed_space", what);
    if (!observed.is_null()) model.field.SetObservedSpace(ParseObservedSpace(observed, what));
  }
  model.metadata = FieldModelMetadata(doc);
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

double ModelToolRadius(const FieldModel& model, const std::string& what) {
  const nlohmann::json& meta = model.metadata;
  if (!meta.is_object() || !meta.contains("training")) return 0.0;
  return RecordedToolRadius(meta.at("training"), what + ": training.tool_radius_m").value_or(0.0);
}

}  // namespace glide
