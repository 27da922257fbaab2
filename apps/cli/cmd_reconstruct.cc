// `glide reconstruct CLOUD --out MESH.ply`: CGAL reconstruction of surface points with
// outward normals (jet smoothing + Advancing Front, surface/reconstruction.h).

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "io/error.h"
#include "io/formats.h"
#include "surface/reconstruction.h"

namespace glide::cli {
namespace {

struct ReconstructArgs {
  std::string cloud, out;
  int neighbors = 0;
  bool no_smoothing = false;
};

void Run(const ReconstructArgs& args) {
  if (std::filesystem::path(args.out).extension() != ".ply") {
    throw InputError(fmt::format("--out {}: expected a .ply file name", args.out));
  }
  if (!std::filesystem::is_regular_file(args.cloud)) throw InputError(fmt::format("{}: no such file", args.cloud));
  ReconstructionOptions options;
  if (args.neighbors > 0) options.smoothing_neighbors = args.neighbors;
  options.smooth = !args.no_smoothing;
  const Reconstruction r = ReconstructSurface(ReadCloud(args.cloud), options, args.cloud.c_str());
  WriteMeshPly(args.out, r.mesh);
  spdlog::info("reconstruct: {} points (spacing {:.2f} mm, noise {:.2f} mm, jet k {}) -> {} faces in {}",
               r.points_used, r.average_spacing_m * 1e3, r.noise_estimate_m * 1e3, r.smoothing_neighbors,
               r.mesh.triangles.cols(), args.out);
}

}  // namespace

void RegisterReconstruct(CLI::App& app) {
  auto args = std::make_shared<ReconstructArgs>();
  CLI::App* sub = app.add_subcommand("reconstruct", "Triangle mesh of surface points with normals (CGAL)");
  sub->add_option("cloud", args->cloud, "Surface points with outward normals (.pcd/.ply/.csv)")->required();
  sub->add_option("--out", args->out, "Output mesh (.ply)")->required();
  sub->add_option("--neighbors", args->neighbors, "Jet-smoothing neighbours (default: from noise and density)")
      ->check(CLI::Range(6, 1000));
  sub->add_flag("--no-smoothing", args->no_smoothing, "Reconstruct the raw points");
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
