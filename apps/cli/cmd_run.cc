// glide run CAPTURE --out DIR: the end-to-end run (apps/pipeline/run.h).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "apps/cli/cli_common.h"
#include "apps/pipeline/run.h"
#include "io/formats.h"
#include "control/contact_simulation.h"
#include "io/error.h"

namespace glide::cli {

void RegisterRun(CLI::App& app) {
  struct Args {
    std::string capture;
    std::optional<double> tool_radius;
    std::string truth;
    std::string out;
    std::string from;
    std::string to;
    std::string preset = "auto";
    std::string controller = "iaac";
    bool one_piece = false;
    bool strict = false;
    std::string pattern = "raster";
    std::string raster_dir;
    RunOptions options;
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = app.add_subcommand("run", "End-to-end run from a depth capture or taught contacts: perceive, fit, validate, plan, gate, "
                                            "closed-loop control simulation, report");
  AddCommonOptions(sub);
  // The capture folder's existence is checked after every option (a bad option is named first).
  sub->add_option("capture", args->capture,
                  "Capture folder (depth.png, camera.json, extrinsics.json, ...) or a taught-contacts CSV")
      ->required();
  sub->add_option("--out", args->out, "Output folder (must be empty or new unless --overwrite)")->required();
  sub->add_flag("--overwrite", args->options.overwrite, "Replace the files of an earlier run in --out");
  sub->add_option("--from", args->from,
                  "Start x0 in the base frame [m] (default: the capture's recorded start, else 5.5 cm above the face)")
      ->check(Vector3Validator());
  sub->add_option("--to", args->to,
                  "Target x* on the surface, base frame [m] (default: the capture's recorded target, else well inside "
                  "the seen face)")
      ->check(Vector3Validator());
  sub->add_flag("--strict", args->strict, "Exit 1 when the verdict fails (a thresholded metric fails)");
  sub->add_option("--preset", args->preset, "Field preset: auto | paper")
      ->check(CLI::IsMember({"auto", "paper"}))
      ->capture_default_str();
  sub->add_option("--time-budget", args->options.fit.time_budget_s, "Fit time budget [s]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_flag("--one-piece", args->one_piece, "Fit one field for the whole cloud (no face / wall-side split)");
  sub->add_option("--fit-seed", args->options.fit.seed, "Seed of the fit's subsampling and split")->check(SeedNumber())->capture_default_str();
  sub->add_option("--tool-radius", args->tool_radius,
                  "Tool radius [m] (default: taught contacts take their capture's scene.json tool_radius_m, else 0; "
                  "a depth capture 0: a point contact)")
      ->check(NonNegativeNumber());
  sub->add_option("--truth", args->truth, "Taught contacts: the truth mesh (PLY) to validate, gate and simulate against");
  sub->add_option("--gate-tolerance", args->options.gate.tolerance,
                  "Non-penetration gate: deepest penetration of the plan accepted [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--controller", args->controller, "iaac | admittance | pos-adaptive | vel-adaptive")
      ->capture_default_str();
  sub->add_option("--period", args->options.controller.period, "Control period T [s]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--desired-force", args->options.loop.desired_force, "Desired contact force [N], compressive")
      ->check(PositiveNumber())
      ->capture_default_str();
  // --hold is checked in the callback: its message says what 0 means.
  sub->add_option("--hold", args->options.loop.hold_time,
                  "Keep pressing at the target for this long after arrival [s] (0: stop on arrival)")
      ->capture_default_str();
  sub->add_option("--ke", args->options.simulation.environment.stiffness, "Simulated environment stiffness [N/m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--unresolved-slope", args->options.controller.contact.unresolved_slope, kUnresolvedSlopeHelp)
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--noise", args->options.simulation.sensor.noise_std, "Simulated force-sensor noise [N]")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--sensor-seed", args->options.simulation.sensor.seed, "Seed of the sensor noise")
      ->check(SeedNumber())
      ->capture_default_str();
  sub->add_option("--region", args->options.region,
                  "Polish a region around x* instead of one stroke: disc:R (geodesic radius R [m]), face (the trusted "
                  "face x* lies on), polygon:FILE (CSV u,v in the capture's depth pixels)");
  sub->add_option("--pattern", args->pattern, "Coverage pattern: raster (boustrophedon passes) or spiral")
      ->check(CLI::IsMember({"raster", "spiral"}))
      ->capture_default_str();
  sub->add_option("--footprint-radius", args->options.coverage.footprint_radius, "The pad's contact radius W [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--stepover", args->options.coverage.stepover,
                  "Distance between passes [m] (default: the footprint radius)")
      ->check(NonNegativeNumber());
  sub->add_option("--raster-dir", args->raster_dir, "Raster passes along x,y,z (default: the region's longest axis)")
      ->check(Vector3Validator());
  sub->add_option("--feed", args->options.program.feed, "A region's feed: the attractor's speed along the path [m/s]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->callback([args] {
    // Every option is checked before the capture is read.
    control::ValidateHold(args->options.loop.hold_time, "--hold");
    RunOptions options = args->options;
    if (!args->from.empty()) options.from = ParseVector3(args->from, "--from");
    if (!args->to.empty()) options.to = ParseVector3(args->to, "--to");
    options.fit.preset = ParseFieldPreset(args->preset);
    options.fit.split_pieces = !args->one_piece;
    options.coverage.pattern = args->pattern == "spiral" ? CoveragePattern::kSpiral : CoveragePattern::kRaster;
    if (!args->raster_dir.empty()) options.coverage.raster_dir = ParseVector3(args->raster_dir, "--raster-dir");
    if (options.region.empty() && !args->raster_dir.empty()) {
      throw InputError("--raster-dir shapes a region: give --region too");
    }
    NamingOption("--controller", [&] { options.controller.kind = control::ParseControllerKind(args->controller); });
    options.controller.plant = control::PlantOf(options.simulation);
    ValidateRunOptions(options);
    if (args->tool_radius) options.tool_radius = *args->tool_radius;
    if (!args->truth.empty()) options.truth = args->truth;
    const std::filesystem::path input(args->capture);
    if (std::filesystem::is_regular_file(input)) {
      if (!LooksLikeContactsCsv(input)) {
        throw InputError(fmt::format("{}: expected a capture folder or a taught-contacts CSV (header t,x,y,z,fx,fy,fz)",
                                     args->capture));
      }
    } else if (!std::filesystem::is_directory(input)) {
      throw InputError(fmt::format("{}: no such capture folder or contacts file", args->capture));
    } else if (options.truth) {
      throw InputError("--truth: only for taught contacts (a capture folder brings its own truth.ply)");
    }
    if (options.truth && !std::filesystem::is_regular_file(*options.truth)) {
      throw InputError(fmt::format("--truth {}: no such mesh file", options.truth->string()));
    }
    const RunResult result = RunEndToEnd(args->capture, args->out, options);
    std::printf("glide run: %s; verdict %s; output in %s\n",
                result.ok ? "ok" : ("failed at " + result.failed_stage).c_str(), result.verdict.c_str(),
                args->out.c_str());
    if (!result.ok) {
      std::fprintf(stderr, "glide: error: %s stage: %s\n", result.failed_stage.c_str(), result.error.c_str());
      throw ExitCode{result.exit_code};
    }
    if (args->strict && !result.all_pass) {
      std::fprintf(stderr, "glide: error: run: the verdict fails (--strict): %s\n", result.verdict.c_str());
      throw ExitCode{1};
    }
  });
}

}  // namespace glide::cli
