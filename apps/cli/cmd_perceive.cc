// `glide perceive INPUT --out FILE`: a capture folder, a contacts.csv or a cloud file
// (PCD/PLY/CSV, organized or not) to surface points with outward normals (docs/perception.md).

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "perception/perception.h"

namespace glide::cli {
namespace {

struct PerceiveArgs {
  std::string input;
  std::string out;
  std::string roi_min, roi_max, seed, viewpoint;
  bool no_table = false;
  PerceptionOptions options;
};

const OptionNames kPerceptionOptionNames = {
    {"roi_min", "--roi-min"},
    {"roi_max", "--roi-max"},
    {"roi", "--roi-min/--roi-max"},
    {"seed", "--seed"},
    {"viewpoint", "--viewpoint"},
    {"edge_jump_ratio", "--edge-jump-ratio"},
    {"plane_distance", "--plane-distance"},
    {"min_plane_fraction", "--min-plane-fraction"},
    {"plane_max_iterations", "--plane-iterations"},
    {"plane_sample_points", "--plane-sample-points"},
    {"cluster_tolerance", "--cluster-tolerance"},
    {"min_cluster_points", "--min-cluster-points"},
    {"outlier_neighbours", "--outlier-neighbours"},
    {"outlier_stddev", "--outlier-stddev"},
    {"voxel_size", "--voxel-size"},
    {"normal_smoothing_px", "--normal-smoothing"},
    {"rim_px", "--rim"},
    {"normal_neighbours", "--normal-neighbours"},
    {"max_surface_variation", "--max-surface-variation"},
    {"max_view_angle_deg", "--max-view-angle"},
    {"contact_force_threshold", "--force-threshold"},
    {"tool_radius", "--tool-radius"},
    {"contact_smoothing_radius", "--contact-smoothing-radius"},
    {"contact_max_spread_deg", "--contact-max-spread"},
};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

void Run(PerceiveArgs& args) {
  PerceptionOptions& o = args.options;
  if (!args.roi_min.empty()) o.roi_min = ParseVector3(args.roi_min, "--roi-min");
  if (!args.roi_max.empty()) o.roi_max = ParseVector3(args.roi_max, "--roi-max");
  if (!args.seed.empty()) o.seed = ParseVector3(args.seed, "--seed");
  if (!args.viewpoint.empty()) o.viewpoint = ParseVector3(args.viewpoint, "--viewpoint");
  o.remove_table = !args.no_table;
  NamingOptions(kPerceptionOptionNames, [&] { o.Validate(); });

  const std::filesystem::path out(args.out);
  const std::string ext = Lower(out.extension().string());
  if (ext != ".pcd" && ext != ".ply" && ext != ".csv") {
    throw InputError(fmt::format("--out {}: expected a .pcd, .ply or .csv file name", args.out));
  }
  const std::filesystem::path input(args.input);
  if (!std::filesystem::exists(input)) throw InputError(fmt::format("{}: no such file or folder", args.input));

  PerceptionResult result;
  if (std::filesystem::is_directory(input)) {
    spdlog::info("perceive: capture folder {}", args.input);
    result = PerceiveCapture(ReadCapture(input), o);
  } else if (LooksLikeContactsCsv(input)) {
    spdlog::info("perceive: taught contacts {}", args.input);
    result = PerceiveContacts(ReadContactsCsv(input), o);
  } else {
    spdlog::info("perceive: cloud file {}", args.input);
    result = PerceiveCloud(ReadCloud(input), o);
  }
  WriteCloud(out, result.cloud);
  const auto reliable = std::count(result.cloud.reliable.begin(), result.cloud.reliable.end(), 1);
  spdlog::info("perceive: wrote {} points ({} with reliable normals) to {}", result.cloud.size(), reliable, args.out);
}

}  // namespace

void RegisterPerceive(CLI::App& app) {
  auto args = std::make_shared<PerceiveArgs>();
  PerceptionOptions& o = args->options;
  CLI::App* sub = app.add_subcommand("perceive", "Depth frame, cloud file or taught contacts to surface points with outward normals");
  sub->add_option("input", args->input, "Capture folder, contacts.csv, or cloud file (.pcd/.ply/.csv)")->required();
  sub->add_option("--out", args->out, "Output cloud (.pcd, .ply or .csv x,y,z,nx,ny,nz)")->required();
  sub->add_option("--roi-min", args->roi_min, "Region of interest, lower corner x,y,z [m, base frame]")
      ->check(Vector3Validator());
  sub->add_option("--roi-max", args->roi_max, "Region of interest, upper corner x,y,z [m, base frame]")
      ->check(Vector3Validator());
  sub->add_option("--seed", args->seed, "Pick the cluster nearest this point x,y,z [m, base frame]")
      ->check(Vector3Validator());
  sub->add_option("--viewpoint", args->viewpoint, "Sensor position for cloud files x,y,z [m]")
      ->check(Vector3Validator());
  sub->add_option("--edge-jump-ratio", o.edge_jump_ratio, "Depth-edge filter: relative depth jump (0 = off)")
      ->capture_default_str();
  sub->add_flag("--no-table", args->no_table, "Do not search for a table plane");
  sub->add_option("--plane-distance", o.plane_distance, "Table plane inlier band [m]")->capture_default_str();
  sub->add_option("--min-plane-fraction", o.min_plane_fraction, "Share of points the table must hold")
      ->capture_default_str();
  sub->add_option("--plane-iterations", o.plane_max_iterations, "RANSAC iterations")->capture_default_str();
  sub->add_option("--plane-sample-points", o.plane_sample_points, "RANSAC runs on at most this many points")
      ->capture_default_str();
  sub->add_option("--cluster-tolerance", o.cluster_tolerance,
                  "Cluster neighbour distance [m] (organized: at 1 m depth, scaled by depth^2)")
      ->capture_default_str();
  sub->add_option("--min-cluster-points", o.min_cluster_points, "Smallest cluster kept")->capture_default_str();
  sub->add_option("--outlier-neighbours", o.outlier_neighbours, "Statistical outlier removal k (0 = off)")
      ->capture_default_str();
  sub->add_option("--outlier-stddev", o.outlier_stddev, "Statistical outlier removal threshold [stddev]")
      ->capture_default_str();
  sub->add_option("--voxel-size", o.voxel_size, "Output spacing [m] (0 = no downsampling)")->capture_default_str();
  sub->add_option("--normal-smoothing", o.normal_smoothing_px, "Organized normals: plane-fit window [px]")
      ->capture_default_str();
  sub->add_option("--rim", o.rim_px, "Organized: pixels within this many of the silhouette are not output [px]")
      ->capture_default_str();
  sub->add_option("--normal-neighbours", o.normal_neighbours, "k-NN PCA normals: k")->capture_default_str();
  sub->add_option("--max-surface-variation", o.max_surface_variation,
                  "Surface variation of the normal's fit above this flags it unreliable")
      ->capture_default_str();
  sub->add_option("--max-view-angle", o.max_view_angle_deg, "Normals more oblique to the view are unreliable [deg]")
      ->capture_default_str();
  sub->add_option("--force-threshold", o.contact_force_threshold, "Taught contacts: |F| above this is contact [N]")
      ->capture_default_str();
  sub->add_option("--tool-radius", o.tool_radius, "Taught contacts: ball tool radius [m]")->capture_default_str();
  sub->add_option("--contact-smoothing-radius", o.contact_smoothing_radius,
                  "Taught contacts: average normals over this radius [m] (0 = off)")
      ->capture_default_str();
  sub->add_option("--contact-max-spread", o.contact_max_spread_deg,
                  "Taught contacts: neighbour normals farther from the mean flag it unreliable [deg]")
      ->capture_default_str();
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
