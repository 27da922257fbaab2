// `glide fit INPUT --out MODEL`: surface points (a capture folder's depth frame or its
// contacts.csv, a cloud file, a contacts.csv) to a distance-field model (docs/model-format.md).

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "apps/pipeline/observed_views.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "perception/perception.h"
#include "surface/field_model.h"
#include "surface/observed_space.h"
#include "surface/svr_fit.h"

namespace glide::cli {
namespace {

struct FitArgs {
  std::string input;
  std::string out;
  std::string preset = "auto";
  std::optional<double> sigma, C, epsilon, fine_sigma;
  bool single_level = false;
  bool one_piece = false;
  std::vector<double> offsets;
  std::vector<double> shell;
  bool no_shell = false;
  bool from_contacts = false;
  std::optional<double> tool_radius;
  FitOptions options;
};

// The surface points, and the capture when they came from its depth frame (its rays carve
// the field's free space).
struct LoadedSurface {
  SurfaceCloud cloud;
  std::optional<Capture> depth_capture;
  PerceptionResult perceived;  // a capture's perception (its fused depth map, its views)
  double tool_radius = 0.0;    // [m] the tool the model is for (taught contacts: the one that taught them)
};

// Taught contacts in `folder` (the one holding contacts.csv and maybe scene.json) to surface
// points: each contact is the tool's centre, the surface one tool radius below it.
LoadedSurface LoadContacts(const std::vector<ContactSample>& contacts, const std::filesystem::path& folder,
                           const std::optional<nlohmann::json>& scene, const FitArgs& args) {
  PerceptionOptions perception;
  perception.tool_radius = TaughtToolRadius(scene, folder, args.tool_radius);
  if (perception.tool_radius == 0.0) {
    spdlog::warn("fit: taught contacts with tool radius 0: the contacts are taken as surface points (give "
                 "--tool-radius when they are a ball tool's centre)");
  }
  LoadedSurface out{PerceiveContacts(contacts, perception).cloud, std::nullopt, {}, perception.tool_radius};
  return out;
}

// Surface points with normals from whatever INPUT is, running perception where needed.
LoadedSurface LoadSurface(const FitArgs& args) {
  const std::filesystem::path input(args.input);
  if (!std::filesystem::exists(input)) throw InputError(fmt::format("{}: no such file or folder", args.input));
  const PerceptionOptions perception;
  if (std::filesystem::is_directory(input)) {
    Capture capture = ReadCapture(input);
    if (args.from_contacts) {
      if (!capture.contacts) {
        throw InputError(fmt::format("{}: --from-contacts but the capture has no contacts.csv", args.input));
      }
      spdlog::info("fit: taught contacts of capture {}", args.input);
      return LoadContacts(*capture.contacts, input, capture.scene, args);
    }
    spdlog::info("fit: depth frame of capture {}", args.input);
    PerceptionResult perceived = PerceiveCapture(capture, perception);
    SurfaceCloud cloud = perceived.cloud;
    return {std::move(cloud), std::move(capture), std::move(perceived), args.tool_radius.value_or(0.0)};
  }
  if (args.from_contacts) throw InputError("--from-contacts needs a capture folder as INPUT");
  if (LooksLikeContactsCsv(input)) {
    spdlog::info("fit: taught contacts {}", args.input);
    const std::filesystem::path folder = input.has_parent_path() ? input.parent_path() : std::filesystem::path(".");
    return LoadContacts(ReadContactsCsv(input), folder, ReadSceneJson(folder), args);
  }
  SurfaceCloud cloud = ReadCloud(input);
  if (cloud.has_normals() && !cloud.organized()) {
    spdlog::info("fit: cloud {} with its own normals", args.input);
    return {std::move(cloud), std::nullopt, {}, args.tool_radius.value_or(0.0)};
  }
  spdlog::info("fit: cloud {} (perception for normals)", args.input);
  return {PerceiveCloud(cloud, perception).cloud, std::nullopt, {}, args.tool_radius.value_or(0.0)};
}

void Run(FitArgs& args) {
  FitOptions& o = args.options;
  o.preset = ParseFieldPreset(args.preset);
  o.sigma = args.sigma;
  o.C = args.C;
  o.epsilon = args.epsilon;
  o.offsets = args.offsets;
  o.fine_sigma = args.fine_sigma;
  o.fine_levels = !args.single_level;
  o.split_pieces = !args.one_piece;
  if (args.no_shell) {
    o.shell_heights = std::vector<double>{};
  } else if (!args.shell.empty()) {
    o.shell_heights = args.shell;
  }
  ValidateFitOptions(o);  // every option, before INPUT is read
  const LoadedSurface surface = LoadSurface(args);
  FieldFit fit = FitDistanceField(surface.cloud, o, args.input);
  fit.options["tool_radius_m"] = surface.tool_radius;  // recorded in the model (training.tool_radius_m)
  if (surface.depth_capture) {
    AttachCaptureObservedSpace(fit.field, surface.perceived, fit.stats.scale.noise, &*surface.depth_capture);
  } else {
    AttachObservedSpace(fit.field, surface.cloud, fit.stats.scale.noise, nullptr);
  }
  WriteFieldModel(args.out, fit);
  const FitStatistics& s = fit.stats;
  fmt::print("fit: preset {}, sigma {:.4g} m, C {:.4g}, epsilon {:.4g} m, offsets {} m\n", args.preset,
             fit.params.sigma, fit.params.C, fit.params.epsilon, fmt::join(fit.offsets, ", "));
  fmt::print("fit: {} input points, {} surface points, {} training samples ({} shell), {} support vectors\n",
             s.input_points, s.surface_points, s.training_samples, s.shell_points, s.support_vectors);
  const std::vector<FieldLevel>& levels = fit.field.levels();
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const SvrParameters& p = l == 0 ? fit.params : fit.fine_params[l - 1];
    fmt::print("fit: level {} ({}): sigma {:.4g} m, C {:.4g}, epsilon {:.4g} m, {} support vectors{}\n", l,
               l == 0 ? "coarse" : "fine, crease band", levels[l].sigma, p.C, p.epsilon, levels[l].coefficients.size(),
               l == 0 ? "" : fmt::format(" ({} crease points)", s.crease_points));
  }
  if (o.preset == FieldPreset::kAuto && levels.size() == 1 && o.fine_levels) {
    fmt::print("fit: no fine level (none beat the coarse field on the held-out points, or no crease)\n");
  }
  for (const PieceSummary& p : fit.pieces) {
    fmt::print("fit: {}: {} points, sigma {:.4g} m, C {:.4g}, epsilon {:.4g} m, {} level(s), {} support vectors, "
               "{:.2f} s, work {:.3g}, held-out RMS {:.3f} mm, normal p95 {:.2f} deg\n",
               p.name, p.input_points, p.params.sigma, p.params.C, p.params.epsilon, p.levels, p.support_vectors,
               p.total_time_s, p.work, p.validation.rms_m * 1e3, p.validation.normal_p95_deg);
  }
  if (o.preset == FieldPreset::kAuto && o.split_pieces) {
    fmt::print("fit: split into face and wall sides: {} ({} pieces; {} steep points given to the face, {} in sides "
               "too small to fit)\n",
               ToString(s.split_outcome), fit.field.piece_count(), s.split_relabelled, s.split_dropped);
    if (s.pieced_validation.probes > 0) {
      fmt::print("fit: on the one-piece fit's held-out probes: one piece RMS {:.3f} mm, normal p95 {:.2f} deg; "
                 "pieces RMS {:.3f} mm, normal p95 {:.2f} deg\n",
                 s.one_piece_validation.rms_m * 1e3, s.one_piece_validation.normal_p95_deg,
                 s.pieced_validation.rms_m * 1e3, s.pieced_validation.normal_p95_deg);
    }
  }
  fmt::print("fit: fit time {:.2f} s (total {:.2f} s, {} candidates), noise estimate {:.2f} mm\n", s.fit_time_s,
             s.total_time_s, s.candidates.size(), s.scale.noise * 1e3);
  double total_work = s.search_work + s.final_work + s.fine_work;
  if (!fit.pieces.empty()) {
    total_work = 0.0;  // every fit the split made
    for (const PieceSummary& p : fit.pieces) total_work += p.work;
  }
  if (!s.candidates.empty()) {
    fmt::print("fit: work {:.3g} of a budget of {:.3g} (libsvm iterations x samples; deterministic)\n",
               total_work, s.work_budget);
  }
  fmt::print("fit: validation RMS {:.3f} mm (max {:.3f} mm) on {} held-out probes, normal p95 {:.2f} deg, "
             "trusted {:.1f} %\n",
             s.validation.rms_m * 1e3, s.validation.max_abs_m * 1e3, s.validation.probes,
             s.validation.normal_p95_deg, s.validation.trusted_fraction * 100.0);
  if (const ObservedSpace* seen = fit.field.observed_space()) {
    const double voxels = static_cast<double>(seen->labels().size());
    fmt::print("fit: observed space: {} voxels of {:.1f} mm, trusted {:.1f} %, free {:.1f} % ({}), unknown {:.1f} %\n",
               seen->labels().size(), seen->voxel() * 1e3, 100.0 * seen->Count(FieldSpace::kTrusted) / voxels,
               100.0 * seen->Count(FieldSpace::kFree) / voxels,
               seen->camera() ? "along the camera's rays" : "the shell above the surface",
               100.0 * seen->Count(FieldSpace::kUnknown) / voxels);
  }
  fmt::print("fit: wrote {}\n", args.out);
}

}  // namespace

void RegisterFit(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  FitOptions& o = args->options;
  CLI::App* sub = app.add_subcommand("fit", "Fit a distance field (epsilon-SVR, Gaussian kernel) to surface points");
  sub->add_option("input", args->input, "Capture folder, contacts.csv, or cloud file (.pcd/.ply/.csv)")->required();
  sub->add_option("--out", args->out, "Model file to write (glide's own format, any name)")->required();
  sub->add_option("--preset", args->preset, "auto (chosen from the data) or paper (C=100, eps=0.01, sigma=0.2)")
      ->check(CLI::IsMember({"auto", "paper"}))
      ->capture_default_str();
  sub->add_option("--sigma", args->sigma, "Kernel width [m] (overrides the preset)");
  sub->add_option("--C", args->C, "SVR penalty C (overrides the preset)");
  sub->add_option("--epsilon", args->epsilon, "SVR tube half-width [m] (overrides the preset)");
  sub->add_option("--fine-sigma", args->fine_sigma,
                  "auto: kernel width [m] of the fine level near creases (default: chosen by validation)");
  sub->add_flag("--single-level", args->single_level, "auto: one level only, no fine level (paper: always)");
  sub->add_flag("--one-piece", args->one_piece,
                "auto: one field for the whole cloud (default: split into face and wall sides, one field each, joined "
                "by a max, when validation prefers it)");
  sub->add_option("--offset", args->offsets, "Offset d [m] for samples at x +/- d n; repeat for several");
  sub->add_option("--shell", args->shell, "Far-field shell heights [m]; repeat for several (default 0.03 0.06 0.10)");
  sub->add_flag("--no-shell", args->no_shell, "No far-field shell");
  sub->add_option("--time-budget", o.time_budget_s,
                  "auto: budget for search and fit, nominal seconds of a deterministic work budget (docs/cli.md)")->capture_default_str();
  sub->add_option("--max-points", o.max_points, "Train on at most this many surface points (voxel subsample)")
      ->capture_default_str();
  sub->add_option("--seed", o.seed, "Random seed (held-out split)")->check(SeedNumber())->capture_default_str();
  sub->add_option("--min-gradient-norm", o.min_gradient_norm, "Below this |grad Gamma| the normal is untrusted")
      ->capture_default_str();
  sub->add_flag("--from-contacts", args->from_contacts, "Capture folder: fit its contacts.csv, not its depth frame");
  sub->add_option("--tool-radius", args->tool_radius,
                  "Radius of the ball tool [m]: taught contacts are its centre (default: the contacts' folder's "
                  "scene.json tool_radius_m, else 0 with a warning; a contradicting value exits 2); recorded in the model "
                  "as the tool it is for")
      ->check(NonNegativeNumber());
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
