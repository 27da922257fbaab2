// `glide camera import`: iai_kinect2 calibration files -> camera.json.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <optional>
#include <string>

#include "apps/cli/cli_common.h"
#include "io/capture.h"
#include "io/kinect2_calibration.h"
#include "io/version.h"

namespace glide::cli {
namespace {

struct ImportOptions {
  std::string ir;
  std::string depth;
  std::string out;
  int width = 512;   // [px] Kinect V2 IR/depth
  int height = 424;  // [px]
};

void RunImport(const ImportOptions& options) {
  const std::optional<std::filesystem::path> depth =
      options.depth.empty() ? std::nullopt : std::optional<std::filesystem::path>(options.depth);
  const CameraIntrinsics camera = ReadIaiKinect2Calibration(options.ir, depth, options.width, options.height);
  const nlohmann::json used = {{"ir", options.ir},
                               {"depth", options.depth},
                               {"width", options.width},
                               {"height", options.height},
                               {"out", options.out}};
  WriteCameraJson(options.out, camera, Provenance(used));
  spdlog::info("camera: {}x{} fx={} fy={} cx={} cy={} depth_offset_m={} -> {}", camera.width, camera.height, camera.fx,
               camera.fy, camera.cx, camera.cy, camera.depth_offset_m, options.out);
}

}  // namespace

void RegisterCamera(CLI::App& app) {
  CLI::App* camera = app.add_subcommand("camera", "Camera calibration files");
  camera->require_subcommand(1);
  CLI::App* import =
      camera->add_subcommand("import", "Convert iai_kinect2 calib_ir.yaml (+ calib_depth.yaml) to camera.json");
  AddCommonOptions(import);
  auto options = std::make_shared<ImportOptions>();
  import->add_option("--ir", options->ir, "iai_kinect2 calib_ir.yaml (cameraMatrix, distortionCoefficients)")
      ->required();
  import->add_option("--depth", options->depth, "iai_kinect2 calib_depth.yaml (depthShift in mm)");
  import->add_option("--out", options->out, "camera.json to write")->required();
  import->add_option("--width", options->width, "image width [px] (Kinect V2 IR: 512)")->check(CLI::Range(1, 100000));
  import->add_option("--height", options->height, "image height [px] (Kinect V2 IR: 424)")
      ->check(CLI::Range(1, 100000));
  import->callback([options] { RunImport(*options);
});
}  // namespace glide::cli

}  // namespace glide::cli
