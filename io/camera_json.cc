// camera.json and extrinsics.json (docs/formats.md), through nlohmann-json.

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "io/atomic_file.h"
#include "io/capture.h"
#include "io/error.h"

namespace glide {
namespace {

using nlohmann::json;

// Rigidity tolerance of T_base_camera: |R^T R - I| and |det R - 1| per entry. Loose enough
// for matrices printed with ~7 significant digits, tight enough to catch scale or shear.
constexpr double kRigidTolerance = 1e-5;

json ParseJsonFile(const std::filesystem::path& path, const char* what) {
  if (!std::filesystem::is_regular_file(path)) throw InputError(fmt::format("{}: {} not found", path.string(), what));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open {}", path.string(), what));
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON ({})", path.string(), e.what()));
  }
  if (!doc.is_object()) throw InputError(fmt::format("{}: expected a JSON object", path.string()));
  return doc;
}

double FiniteNumber(const json& doc, const char* key, const std::filesystem::path& path) {
  const auto it = doc.find(key);
  if (it == doc.end()) throw InputError(fmt::format("{}: missing key '{}'", path.string(), key));
  if (!it->is_number()) {
    throw InputError(fmt::format("{}: '{}' is {}, expected a number", path.string(), key, it->dump()));
  }
  const double value = it->get<double>();
  if (!std::isfinite(value)) throw InputError(fmt::format("{}: '{}' is not finite", path.string(), key));
  return value;
}

double PositiveNumber(const json& doc, const char* key, const std::filesystem::path& path) {
  const double value = FiniteNumber(doc, key, path);
  if (value <= 0.0) throw InputError(fmt::format("{}: '{}' is {}, expected > 0", path.string(), key, value));
  return value;
}

int PositiveInt(const json& doc, const char* key, const std::filesystem::path& path) {
  const auto it = doc.find(key);
  if (it == doc.end()) throw InputError(fmt::format("{}: missing key '{}'", path.string(), key));
  if (!it->is_number_integer() || it->get<long long>() <= 0 || it->get<long long>() > 1'000'000) {
    throw InputError(fmt::format("{}: '{}' is {}, expected a positive integer", path.string(), key, it->dump()));
  }
  return static_cast<int>(it->get<long long>());
}

}  // namespace

void ValidateCamera(const CameraIntrinsics& camera, const std::string& what) {
  if (camera.width <= 0 || camera.height <= 0) {
    throw InputError(
        fmt::format("{}: image size {}x{}, expected positive width and height", what, camera.width, camera.height));
  }
  const auto check = [&](double value, const char* name, bool positive) {
    if (!std::isfinite(value) || (positive && value <= 0.0)) {
      throw InputError(
          fmt::format("{}: {} is {}, expected a finite{} number", what, name, value, positive ? " positive" : ""));
    }
  };
  check(camera.fx, "fx", true);
  check(camera.fy, "fy", true);
  check(camera.cx, "cx", false);
  check(camera.cy, "cy", false);
  check(camera.depth_scale, "depth_scale", true);
  check(camera.depth_offset_m, "depth_offset_m", false);
  if (camera.distortion) {
    static constexpr const char* kNames[5] = {"distortion k1", "distortion k2", "distortion p1", "distortion p2",
                                              "distortion k3"};
    for (std::size_t i = 0; i < 5; ++i) check((*camera.distortion)[i], kNames[i], false);
  }
}

CameraIntrinsics ReadCameraJson(const std::filesystem::path& path) {
  const json doc = ParseJsonFile(path, "camera.json");
  CameraIntrinsics camera;
  camera.width = PositiveInt(doc, "width", path);
  camera.height = PositiveInt(doc, "height", path);
  camera.fx = PositiveNumber(doc, "fx", path);
  camera.fy = PositiveNumber(doc, "fy", path);
  camera.cx = FiniteNumber(doc, "cx", path);
  camera.cy = FiniteNumber(doc, "cy", path);
  if (doc.contains("depth_scale")) camera.depth_scale = PositiveNumber(doc, "depth_scale", path);
  if (doc.contains("depth_offset_m")) camera.depth_offset_m = FiniteNumber(doc, "depth_offset_m", path);
  if (doc.contains("distortion") && !doc["distortion"].is_null()) {
    const json& d = doc["distortion"];
    if (!d.is_array() || d.size() != 5) {
      throw InputError(fmt::format("{}: 'distortion' is {}, expected [k1, k2, p1, p2, k3]", path.string(), d.dump()));
    }
    std::array<double, 5> k{};
    for (std::size_t i = 0; i < 5; ++i) {
      if (!d[i].is_number() || !std::isfinite(d[i].get<double>())) {
        throw InputError(
            fmt::format("{}: 'distortion'[{}] is {}, expected a finite number", path.string(), i, d[i].dump()));
      }
      k[i] = d[i].get<double>();
    }
    camera.distortion = k;
  }
  return camera;
}

void WriteCameraJson(const std::filesystem::path& path, const CameraIntrinsics& camera,
                     const nlohmann::json& provenance) {
  ValidateCamera(camera, path.string());
  json doc = {{"width", camera.width},
              {"height", camera.height},
              {"fx", camera.fx},
              {"fy", camera.fy},
              {"cx", camera.cx},
              {"cy", camera.cy},
              {"depth_scale", camera.depth_scale},
              {"depth_offset_m", camera.depth_offset_m}};
  if (camera.distortion) doc["distortion"] = *camera.distortion;
  if (!provenance.is_null()) doc["provenance"] = provenance;
  WriteFileAtomically(path, [&](std::ostream& out) { out << doc.dump(2) << '\n'; });
}

void WriteCameraJson(const std::filesystem::path& path, const CameraIntrinsics& camera) {
  WriteCameraJson(path, camera, nullptr);
}

void ValidateRigid(const Eigen::Matrix4d& T, const std::string& what) {
  if (!T.allFinite()) throw InputError(fmt::format("{}: transform has non-finite entries", what));
  const Eigen::RowVector4d last_row = T.row(3);
  if ((last_row - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > kRigidTolerance) {
    throw InputError(fmt::format("{}: last row is [{} {} {} {}], expected [0 0 0 1]", what, last_row(0), last_row(1),
                                 last_row(2), last_row(3)));
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality > kRigidTolerance) {
    throw InputError(
        fmt::format("{}: rotation part is not orthonormal (max |R^T R - I| = {:.3g}, tolerance {:g}): "
                    "not a rigid transform",
                    what, orthogonality, kRigidTolerance));
  }
  const double det = R.determinant();
  if (std::abs(det - 1.0) > kRigidTolerance) {
    throw InputError(
        fmt::format("{}: rotation part has determinant {:.6g}, expected +1 (a reflection is not rigid)", what, det));
  }
}

Eigen::Isometry3d ReadExtrinsicsJson(const std::filesystem::path& path) {
  const json doc = ParseJsonFile(path, "extrinsics.json");
  const auto it = doc.find("T_base_camera");
  if (it == doc.end()) throw InputError(fmt::format("{}: missing key 'T_base_camera'", path.string()));
  if (!it->is_array() || it->size() != 16) {
    throw InputError(fmt::format("{}: 'T_base_camera' must be an array of 16 numbers (row-major 4x4)", path.string()));
  }
  Eigen::Matrix4d T;
  for (int i = 0; i < 16; ++i) {
    const json& v = (*it)[static_cast<std::size_t>(i)];
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      throw InputError(
          fmt::format("{}: 'T_base_camera'[{}] is {}, expected a finite number", path.string(), i, v.dump()));
    }
    T(i / 4, i % 4) = v.get<double>();
  }
  ValidateRigid(T, path.string() + ": T_base_camera");
  Eigen::Isometry3d isometry = Eigen::Isometry3d::Identity();
  isometry.linear() = T.topLeftCorner<3, 3>();
  isometry.translation() = T.topRightCorner<3, 1>();
  return isometry;
}

void WriteExtrinsicsJson(const std::filesystem::path& path, const Eigen::Isometry3d& T_base_camera) {
  const Eigen::Matrix4d T = T_base_camera.matrix();
  ValidateRigid(T, path.string() + ": T_base_camera");
  json values = json::array();
  for (int i = 0; i < 16; ++i) values.push_back(T(i / 4, i % 4));
  const json doc = {{"T_base_camera", values}};
  WriteFileAtomically(path, [&](std::ostream& out) { out << doc.dump(2) << '\n'; });
}

}  // namespace glide
