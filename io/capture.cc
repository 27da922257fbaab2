// ReadCapture: a whole capture folder, every file validated (docs/formats.md).

#include "io/capture.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "io/formats.h"

namespace glide {

namespace {

// The entries of `folder` that are not hidden (names starting with '.': .DS_Store and the
// like), sorted by name; `check(entry)` refuses the others by throwing.
template <class Check>
std::vector<std::filesystem::path> SortedEntries(const std::filesystem::path& folder, Check&& check) {
  std::vector<std::filesystem::path> paths;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    if (entry.path().filename().string().starts_with('.')) continue;
    check(entry);
    paths.push_back(entry.path());
  }
  if (error) throw InputError(fmt::format("{}: cannot list the folder ({})", folder.string(), error.message()));
  std::sort(paths.begin(), paths.end(),
            [](const auto& a, const auto& b) { return a.filename().string() < b.filename().string(); });
  return paths;
}

}  // namespace

std::filesystem::path CaptureDepthPath(const std::filesystem::path& folder) {
  std::error_code error;
  if (std::filesystem::is_directory(folder / "depth", error)) return folder / "depth";
  return folder / "depth.png";
}

bool IsCaptureFolder(const std::filesystem::path& folder) {
  std::error_code error;
  return std::filesystem::is_regular_file(folder / "depth.png", error) ||
         std::filesystem::is_directory(folder / "depth", error) || std::filesystem::is_directory(folder / "views", error);
}

std::vector<DepthImage> ReadDepthFrames(const std::filesystem::path& folder, const CameraIntrinsics& camera) {
  const auto single = folder / "depth.png";
  const auto many = folder / "depth";
  const bool has_many = std::filesystem::is_directory(many);
  if (has_many && std::filesystem::exists(single)) {
    throw InputError(fmt::format("{}: holds both depth.png and depth/ (expected one: a single frame, or a folder of "
                                 "frames of the same view)",
                                 folder.string()));
  }
  if (!has_many) {
    std::vector<DepthImage> frames{ReadDepthPng(single)};
    ValidateDepthAgainstCamera(frames.front(), camera, single);
    return frames;
  }
  const std::vector<std::filesystem::path> paths = SortedEntries(many, [](const auto& entry) {
    if (!entry.is_regular_file() || entry.path().extension() != ".png") {
      throw InputError(fmt::format("{}: not a depth frame (depth/ holds only 16-bit PNG frames, *.png)",
                                   entry.path().string()));
    }
  });
  if (paths.empty()) {
    throw InputError(fmt::format("{}: no depth frame (expected 16-bit PNGs such as 000000.png)", many.string()));
  }
  std::vector<DepthImage> frames;
  frames.reserve(paths.size());
  for (const auto& path : paths) {
    frames.push_back(ReadDepthPng(path));
    ValidateDepthAgainstCamera(frames.back(), camera, path);
  }
  return frames;
}

namespace {

// The views of a multi-view capture: every subfolder of views/, in lexical order of names.
std::vector<Capture> ReadViews(const std::filesystem::path& folder) {
  for (const char* own : {"depth.png", "depth", "camera.json", "extrinsics.json"}) {
    if (std::filesystem::exists(folder / own)) {
      throw InputError(fmt::format("{}: holds both views/ and {} (a multi-view capture keeps each view's depth, "
                                   "camera.json and extrinsics.json in its views/<name>/ folder)",
                                   folder.string(), own));
    }
  }
  const std::vector<std::filesystem::path> paths = SortedEntries(folder / "views", [](const auto& entry) {
    if (!entry.is_directory()) {
      throw InputError(fmt::format("{}: not a view (views/ holds one capture folder per camera pose)",
                                   entry.path().string()));
    }
  });
  if (paths.empty()) {
    throw InputError(fmt::format("{}: no view (expected capture folders such as views/front/)", (folder / "views").string()));
  }
  std::vector<Capture> views;
  for (const auto& path : paths) {
    if (std::filesystem::exists(path / "views")) {
      throw InputError(fmt::format("{}: a view holds views/ (views do not nest)", path.string()));
    }
    views.push_back(ReadCapture(path));
  }
  return views;
}

}  // namespace

Capture ReadCapture(const std::filesystem::path& folder) {
  if (!std::filesystem::is_directory(folder)) {
    throw InputError(
        fmt::format("{}: capture folder not found (expected depth.png or depth/, and camera.json in it)", folder.string()));
  }
  Capture capture;
  capture.folder = folder;
  if (std::filesystem::is_directory(folder / "views")) {
    capture.views = ReadViews(folder);
  } else {
    capture.camera = ReadCameraJson(folder / "camera.json");
    capture.frames = ReadDepthFrames(folder, capture.camera);
    if (std::filesystem::exists(folder / "extrinsics.json")) {
      capture.T_base_camera = ReadExtrinsicsJson(folder / "extrinsics.json");
    }
  }
  if (std::filesystem::exists(folder / "contacts.csv")) capture.contacts = ReadContactsCsv(folder / "contacts.csv");
  if (std::filesystem::exists(folder / "truth.ply")) capture.truth = ReadMeshPly(folder / "truth.ply");
  capture.scene = ReadSceneJson(folder);
  return capture;
}

std::optional<nlohmann::json> ReadSceneJson(const std::filesystem::path& folder) {
  const auto scene_path = folder / "scene.json";
  if (!std::filesystem::exists(scene_path)) return std::nullopt;
  std::ifstream in(scene_path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open", scene_path.string()));
  nlohmann::json scene;
  try {
    scene = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("{}: not valid JSON ({})", scene_path.string(), e.what()));
  }
  if (!scene.is_object()) throw InputError(fmt::format("{}: expected a JSON object", scene_path.string()));
  return scene;
}

std::optional<double> RecordedToolRadius(const nlohmann::json& object, const std::string& what) {
  if (!object.is_object() || !object.contains("tool_radius_m")) return std::nullopt;
  const nlohmann::json& r = object.at("tool_radius_m");
  if (!r.is_number() || !std::isfinite(r.get<double>()) || r.get<double>() < 0.0) {
    throw InputError(fmt::format("{} = {}; expected a finite number >= 0 [m]", what, r.dump()));
  }
  return r.get<double>();
}

double TaughtToolRadius(const std::optional<nlohmann::json>& scene, const std::filesystem::path& folder,
                        std::optional<double> given) {
  const std::string scene_path = (folder / "scene.json").string();
  const std::optional<double> recorded = scene ? RecordedToolRadius(*scene, scene_path + ": tool_radius_m") : std::nullopt;
  if (given && recorded && std::abs(*given - *recorded) > 1e-9) {
    throw InputError(fmt::format("--tool-radius {} m contradicts {}'s tool_radius_m = {} m", *given, scene_path, *recorded));
  }
  return given ? *given : recorded.value_or(0.0);
}

}  // namespace glide
