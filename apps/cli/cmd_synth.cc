// `glide synth SCENE|--mesh FILE --out DIR`: a synthetic Kinect V2 capture with ground truth.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "apps/synth/synth.h"
#include "io/error.h"

namespace glide::cli {

void RegisterSynth(CLI::App& app) {
  struct Args {
    synth::SynthOptions options;
    std::string scene;
    std::string mesh;
    std::string out;
    bool overwrite = false;
    bool no_noise = false;
    bool no_distortion = false;
    std::string extrinsic_error;  // "MM,DEG"
  };
  auto args = std::make_shared<Args>();
  CLI::App* sub = app.add_subcommand("synth", "Render a synthetic Kinect V2 capture (depth, camera, truth, contacts)");
  AddCommonOptions(sub);
  sub->add_option("scene", args->scene, "Built-in scene: mirror, plane or wave (or give --mesh FILE)");
  sub->add_option("--mesh", args->mesh, "PLY triangle mesh to place on the table instead of a built-in scene");
  sub->add_option("--mesh-up", args->options.mesh.up,
                  "The mesh's axis that points up on the table: auto (its mean normal), +x, -x, +y, -y, +z, -z")
      ->check(CLI::IsMember({"auto", "+x", "-x", "+y", "-y", "+z", "-z"}))
      ->capture_default_str();
  sub->add_option("--mesh-yaw", args->options.mesh.yaw_deg, "Turn the mesh about the vertical after --mesh-up [deg]")
      ->check(FiniteNumber())
      ->capture_default_str();
  sub->add_option("--mesh-scale", args->options.mesh.scale, "Scale the mesh about its centre (0.001: millimetres)")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--out", args->out, "Output folder (must be empty unless --overwrite)")->required();
  sub->add_flag("--overwrite", args->overwrite, "Replace the capture in a non-empty output folder");
  sub->add_option("--seed", args->options.seed, "Random seed (noise, dropouts, contacts)")->check(SeedNumber())->capture_default_str();
  sub->add_option("--frames", args->options.frames,
                  "Frames of the view, each with its own noise and dropouts (more than 1: written as depth/000000.png, ...)")
      ->check(CLI::Range(1, 300))
      ->capture_default_str();
  sub->add_option("--views", args->options.views,
                  "Views around the workpiece, 360/K deg apart in azimuth (more than 1: written as views/view0, ...)")
      ->check(CLI::Range(1, 12))
      ->capture_default_str();
  sub->add_option("--extrinsic-error", args->extrinsic_error,
                  "MM,DEG: every view but the first records its camera centre MM off and its orientation DEG turned "
                  "(a hand-eye calibration's error)");
  sub->add_flag("--no-noise", args->no_noise, "Ideal depth: no noise, dropouts or flying pixels (still 1 mm steps)");
  sub->add_option("--noise-sigma", args->options.noise.sigma_ref_m, "Range noise std at 0.8 m, normal incidence [m]")
      ->capture_default_str();
  sub->add_option("--noise-max", args->options.noise.sigma_max_m, "Largest range noise std [m]")->capture_default_str();
  sub->add_option("--dropout", args->options.noise.dropout_rate, "Fraction of pixels lost at random")->capture_default_str();
  sub->add_option("--flying", args->options.noise.flying_pixel_rate, "Chance an edge pixel becomes a flying pixel")
      ->capture_default_str();
  sub->add_option("--max-incidence", args->options.noise.max_incidence_deg, "Grazing limit [deg]")->capture_default_str();
  sub->add_flag("--no-distortion", args->no_distortion, "Write no lens distortion (pinhole rays)");
  sub->add_option("--tool-radius", args->options.contacts.tool_radius_m, "Ball tool radius of the taught contacts [m]")
      ->capture_default_str();
  sub->add_option("--camera-distance", args->options.camera.distance_m, "Camera distance from the workpiece [m]")
      ->capture_default_str();
  sub->add_option("--camera-elevation", args->options.camera.elevation_deg, "Camera elevation above the table [deg]")
      ->capture_default_str();
  sub->callback([args] {
    synth::SynthOptions options = args->options;
    if (!args->mesh.empty() && !args->scene.empty()) {
      throw InputError(fmt::format("synth: give a scene name ('{}') or --mesh FILE, not both", args->scene));
    }
    if (!args->mesh.empty()) {
      options.scene = "mesh";
      options.mesh_path = args->mesh;
    } else if (!args->scene.empty()) {
      options.scene = args->scene;
    } else {
      throw InputError("synth: no scene (expected mirror, plane, wave, or --mesh FILE)");
    }
    if (!args->extrinsic_error.empty()) {
      const std::vector<double> e =
          ParseNumbers(args->extrinsic_error, "--extrinsic-error", 2, "MM,DEG", "two numbers MM,DEG");
      options.extrinsic_error_mm = e[0];
      options.extrinsic_error_deg = e[1];
    }
    options.noise.enabled = !args->no_noise;
    options.distortion = !args->no_distortion;
    // Every option before the mesh is read or anything is rendered.
    NamingOptions({{"noise.sigma_ref_m", "--noise-sigma"},
                   {"noise.sigma_max_m", "--noise-max"},
                   {"noise.dropout_rate", "--dropout"},
                   {"noise.flying_pixel_rate", "--flying"},
                   {"noise.max_incidence_deg", "--max-incidence"},
                   {"contacts.tool_radius_m", "--tool-radius"},
                   {"camera.distance_m", "--camera-distance"},
                   {"camera.elevation_deg", "--camera-elevation"},
                   {"extrinsic_error_mm", "--extrinsic-error"},
                   {"extrinsic_error_deg", "--extrinsic-error"}},
                  [&] { options.Validate(); });
    if (!args->mesh.empty() && !std::filesystem::is_regular_file(args->mesh)) {
      throw InputError(fmt::format("--mesh {}: no such file", args->mesh));
    }
    if (options.views > 1) {
      const std::vector<synth::SynthCapture> views = synth::SynthesizeViews(options);
      synth::WriteViews(args->out, views, args->overwrite);
      spdlog::info("synth: scene {}, {} views, {} contact rows, seed {}", views.front().scene.name, views.size(),
                   views.front().contacts.size(), options.seed);
      std::printf("%s\n", args->out.c_str());
      return;
    }
    const synth::SynthCapture capture = synth::Synthesize(options);
    synth::WriteCapture(args->out, capture, args->overwrite);
    spdlog::info("synth: scene {}, {} contact rows, seed {}", capture.scene.name, capture.contacts.size(), options.seed);
    std::printf("%s\n", args->out.c_str());
  });
}

}  // namespace glide::cli
