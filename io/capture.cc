// ReadCapture: a whole capture folder, every file validated (docs/formats.md).

#include "io/capture.h"

#include <fmt/format.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "io/formats.h"

namespace glide {

Capture ReadCapture(const std::filesystem::path& folder) {
  if (!std::filesystem::is_directory(folder)) {
    throw InputError(
        fmt::format("{}: capture folder not found (expected depth.png and camera.json in it)", folder.string()));
  }
  Capture capture;
  capture.folder = folder;
  capture.camera = ReadCameraJson(folder / "camera.json");
  capture.depth = ReadDepthPng(folder / "depth.png");
  ValidateDepthAgainstCamera(capture.depth, capture.camera, folder / "depth.png");
  if (std::filesystem::exists(folder / "extrinsics.json")) {
    capture.T_base_camera = ReadExtrinsicsJson(folder / "extrinsics.json");
  }
  if (std::filesystem::exists(folder / "contacts.csv")) capture.contacts = ReadContactsCsv(folder / "contacts.csv");
  if (std::filesystem::exists(folder / "truth.ply")) capture.truth = ReadMeshPly(folder / "truth.ply");
  const auto scene_path = folder / "scene.json";
  if (std::filesystem::exists(scene_path)) {
    std::ifstream in(scene_path, std::ios::binary);
    if (!in) throw InputError(fmt::format("{}: cannot open", scene_path.string()));
    try {
      capture.scene = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(fmt::format("{}: not valid JSON ({})", scene_path.string(), e.what()));
    }
    if (!capture.scene->is_object()) throw InputError(fmt::format("{}: expected a JSON object", scene_path.string()));
  }
  return capture;
}

}  // namespace glide
