// `glide plan --model MODEL --from x,y,z --to x,y,z [--mesh MESH] --out TRAJ.csv`: the LMDS
// trajectory from a start to a target on the learned surface (docs/method.md section 2),
// checked by the non-penetration gate against MESH, written as TRAJ.csv and TRAJ.json.
// A start or target in unknown space exits 3 and writes nothing. A plan that fails the gate
// or whose next step enters unknown space exits 3 and leaves no TRAJ.csv (the rejected
// samples go to TRAJ.rejected.csv, the verdict to TRAJ.json); one that does not reach the
// target otherwise exits 1.

#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "apps/pipeline/region_setup.h"
#include "apps/report/field_report.h"
#include "control/controller.h"
#include "io/atomic_file.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"
#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/coverage.h"
#include "planning/coverage_metrics.h"
#include "planning/plan_summary.h"
#include "planning/program.h"
#include "planning/run_points.h"
#include "planning/trajectory.h"
#include "surface/field_model.h"
#include "surface/mesh_scene.h"

namespace glide::cli {
namespace {

struct PlanArgs {
  std::string model, from, to, mesh, out;
  std::string region, pattern = "raster", raster_dir, capture, cloud;
  CoverageOptions coverage;
  ProgramOptions program;
  LmdsOptions lmds;
  double landing_band = std::numeric_limits<double>::quiet_NaN();  // unset: from the model's held-out RMS
  std::optional<double> tool_radius;  // unset: the model's training.tool_radius_m
  IntegrationOptions integration;
  GateOptions gate;
};

std::filesystem::path WithSuffix(const std::filesystem::path& csv, const std::string& suffix) {
  std::filesystem::path p = csv;
  p.replace_extension(suffix);
  return p;
}

void WriteJson(const std::filesystem::path& path, const nlohmann::json& j) {
  WriteFileAtomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
}

void Run(PlanArgs& args) {
  const Eigen::Vector3d from = ParseVector3(args.from, "--from");
  const Eigen::Vector3d to = ParseVector3(args.to, "--to");
  // Every option before the model is read (CLI11 checked each on its own).
  args.lmds.tool_radius = args.tool_radius.value_or(0.0);
  NamingOptions({{"kappa", "--kappa"},
                 {"v", "--v"},
                 {"taper_radius", "--taper-radius"},
                 {"tool_radius", "--tool-radius"},
                 {"contact_gain", "--contact-gain"},
                 {"contact_band", "--contact-band"},
                 {"max_target_offset", "--max-target-offset"},
                 {"landing_speed", "--landing-speed"},
                 {"feed", "--feed"},
                 {"time_step", "--time-step"},
                 {"max_steps", "--max-steps"},
                 {"convergence_tolerance", "--convergence-tolerance"},
                 {"max_start_penetration", "--max-start-penetration"},
                 {"tolerance", "--tolerance"},
                 {"search_radius", "--search-radius"}},
                [&] {
                  ValidateLmdsOptions(args.lmds);
                  ValidateIntegrationOptions(args.integration);
                  ValidateGateOptions(args.gate);
                });
  std::optional<RegionSpec> region;
  if (!args.region.empty()) {
    args.coverage.pattern = args.pattern == "spiral" ? CoveragePattern::kSpiral : CoveragePattern::kRaster;
    if (!args.raster_dir.empty()) args.coverage.raster_dir = ParseVector3(args.raster_dir, "--raster-dir");
    args.program.feed = args.lmds.feed > 0.0 ? args.lmds.feed : args.program.feed;
    NamingOptions({{"footprint_radius", "--footprint-radius"},
                   {"stepover", "--stepover"},
                   {"raster_dir", "--raster-dir"},
                   {"feed", "--feed"},
                   {"retract_height", "--retract-height"}},
                  [&] {
                    args.coverage.Validate();
                    args.program.Validate();
                  });
    if (!args.cloud.empty() && ParseRegion(args.region, "--region").kind != RegionKind::kFace) {
      throw InputError("--cloud restricts a face region: it applies to --region face only");
    }
  } else if (!args.raster_dir.empty() || !args.capture.empty() || !args.cloud.empty()) {
    throw InputError("--raster-dir, --capture and --cloud shape a region: give --region too");
  }
  const std::filesystem::path out(args.out);
  if (out.extension() != ".csv") throw InputError(fmt::format("--out {}: expected a .csv file name", args.out));
  if (out.has_parent_path() && !std::filesystem::is_directory(out.parent_path())) {
    throw InputError(fmt::format("--out {}: folder {} does not exist", args.out, out.parent_path().string()));
  }

  if (!std::isnan(args.landing_band) && !(args.landing_band >= 0.0 && std::isfinite(args.landing_band))) {
    throw InputError(fmt::format("--landing-band {}: expected a band >= 0 [m]", args.landing_band));
  }
  const FieldModel model = ReadFieldModel(args.model);
  // The tool radius is part of the data: contacts taught with a tool of radius r are fitted
  // with it (the model's training.tool_radius_m), and the tool's centre follows Gamma = r.
  const double recorded = ModelToolRadius(model, args.model);
  if (args.tool_radius && recorded > 0.0 && std::abs(*args.tool_radius - recorded) > 1e-9) {
    throw InputError(fmt::format("--tool-radius {} m contradicts {}'s training.tool_radius_m = {} m (the tool it was "
                                 "fitted for)",
                                 *args.tool_radius, args.model, recorded));
  }
  args.lmds.tool_radius = args.tool_radius.value_or(recorded);
  if (!args.tool_radius && recorded > 0.0) {
    spdlog::info("plan: tool radius {} m from the model's training.tool_radius_m", recorded);
  }
  args.gate.tool_radius = args.lmds.tool_radius;
  if (!args.region.empty()) {
    args.coverage.tool_radius = args.lmds.tool_radius;
    region = ResolveRegion(args.region, "--region",
                           args.capture.empty() ? std::nullopt : std::optional<std::filesystem::path>(args.capture),
                           args.lmds.tool_radius);
  }
  args.lmds.landing_band = std::isnan(args.landing_band)
                               ? LandingBand(report::FieldErrorFromMetadata(model.metadata).heldout_rms_raw_m)
                               : args.landing_band;
  spdlog::info("plan: landing at {:.1f} mm/s within {:.2f} mm of the surface", args.lmds.landing_speed * 1e3,
               args.lmds.landing_band * 1e3);
  std::optional<MeshScene> scene;
  if (!args.mesh.empty()) {
    scene.emplace(ReadMeshPly(args.mesh), args.mesh);
  } else {
    spdlog::warn("plan: no --mesh: the trajectory is not checked by the non-penetration gate");
  }

  std::optional<RegionProgram> program;
  std::unique_ptr<Lmds<DistanceField>> lmds;
  PlannedTrajectory traj;
  if (region) {
    if (region->kind == RegionKind::kFace) {
      if (!args.cloud.empty()) {
        RestrictToSeenFace(*region, SeenFacePoints(ReadCloud(args.cloud), RunPointsOptions{}), args.lmds.tool_radius);
      } else {
        spdlog::warn("plan: --region face without --cloud: the face follows the field up to the workpiece's edge, "
                     "which the field rounds off (give the fitted cloud to end it where the data saw it)");
      }
    }
    program = PlanRegion(model.field, to, *region, args.coverage);
    lmds = std::make_unique<Lmds<DistanceField>>(model.field, program->path.points.front(),
                                                 ProgramLmdsOptions(args.lmds, args.program));
    traj = IntegrateProgram(*lmds, from, program->path, args.program, args.integration);
  } else {
    lmds = std::make_unique<Lmds<DistanceField>>(model.field, to, args.lmds);
    spdlog::info("plan: target ({:.4f}, {:.4f}, {:.4f}) projected to ({:.4f}, {:.4f}, {:.4f})", to.x(), to.y(), to.z(),
                 lmds->target().x(), lmds->target().y(), lmds->target().z());
    traj = IntegrateTrajectory(*lmds, from, args.integration);
  }
  spdlog::info("plan: {} after {} steps ({:.3f} s), {:.2e} m from the target, path {:.4f} m", StopReasonName(traj.stop),
               traj.steps, traj.duration_s, traj.final_error_m, traj.path_length_m);

  std::optional<GateReport> gate;
  if (scene) {
    gate = CheckPenetration(*scene, traj.samples, args.gate);
    spdlog::info("plan: gate: {}", gate->Describe());
  }

  nlohmann::json summary = PlanSummaryJson(traj, args.lmds.tool_radius, gate ? &*gate : nullptr);
  if (program) {
    summary["region"] = RegionJson(*program, args.coverage);
    if (scene && traj.reached) {
      // The planned contact samples' coverage of the region on the mesh.
      const Eigen::Matrix3Xd c = PlannedContacts(traj.samples);
      CoverageMetricsOptions measure;
      measure.footprint_radius = args.coverage.footprint_radius;
      measure.tool_radius = args.lmds.tool_radius;
      measure.seen = [&model](const Eigen::Vector3d& x) { return model.field.Space(x) == FieldSpace::kTrusted; };
      const CoverageMetrics coverage =
          MeasureCoverage(*scene, program->region, c,
                          std::vector<double>(static_cast<std::size_t>(c.cols()), args.integration.time_step), measure);
      summary["coverage"] = CoverageJson(coverage);
      spdlog::info("plan: covers {:.1f} % of the region on {} ({:.1f} % of the contact samples outside it)",
                   100.0 * coverage.covered_fraction, args.mesh, 100.0 * coverage.outside_fraction);
    }
  }
  const nlohmann::json options = {{"model", args.model},
                                  {"mesh", args.mesh.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.mesh)},
                                  {"from_m", {from.x(), from.y(), from.z()}},
                                  {"to_m", {to.x(), to.y(), to.z()}},
                                  {"lmds", ToJson(args.lmds)},
                                  {"integration", ToJson(args.integration)},
                                  {"gate", ToJson(args.gate)},
                                  {"region", args.region.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.region)},
                                  {"coverage", args.coverage.ToJson()},
                                  {"program", args.program.ToJson()},
                                  {"capture", args.capture.empty() ? nlohmann::json(nullptr) : nlohmann::json(args.capture)}};
  summary["provenance"] = Provenance(options);

  const std::filesystem::path json_path = WithSuffix(out, ".json");
  const std::filesystem::path rejected = WithSuffix(out, ".rejected.csv");
  const bool passed = traj.reached && (!gate || gate->penetration_free);
  if (!passed) {
    // Nothing that looks like a usable trajectory: drop a previous run's CSV at this path.
    std::error_code ignored;
    std::filesystem::remove(out, ignored);
    WriteTrajectoryCsv(rejected, traj.samples);
    summary["rejected_trajectory"] = rejected.string();
    const bool into_unknown =
        traj.stop == StopReason::kLeftTrustedRegion && model.field.Space(traj.refused_step) == FieldSpace::kUnknown;
    summary["error"] = gate && !gate->penetration_free ? gate->Describe()
                       : into_unknown ? fmt::format("the next step {} is in unknown space",
                                                    internal::FormatPoint(traj.refused_step))
                                      : fmt::format("did not reach the target ({})", StopReasonName(traj.stop));
    WriteJson(json_path, summary);
    if (gate && !gate->penetration_free) RequirePenetrationFree(*gate, "planned trajectory");  // exit 3
    if (into_unknown) internal::RefuseUnknownSpace("the plan's next step", traj.refused_step);  // exit 3
    throw Error(fmt::format("the plan stopped ({}) {:.4f} m from the target after {} steps; nothing written to {} "
                            "(samples in {})",
                            StopReasonName(traj.stop), traj.final_error_m, traj.steps, args.out, rejected.string()));
  }
  std::error_code ignored;
  std::filesystem::remove(rejected, ignored);
  WriteTrajectoryCsv(out, traj.samples);
  WriteJson(json_path, summary);
  spdlog::info("plan: wrote {} samples to {} and {}", traj.samples.size(), args.out, json_path.string());
}

}  // namespace

void RegisterPlan(CLI::App& app) {
  auto args = std::make_shared<PlanArgs>();
  CLI::App* sub = app.add_subcommand("plan", "Plan the LMDS contact trajectory from a start to a target on the surface");
  sub->add_option("--model", args->model, "Distance-field model file (from glide fit)")->required();
  sub->add_option("--from", args->from, "Start x,y,z [m, base frame], above the surface")
      ->required()
      ->check(Vector3Validator());
  sub->add_option("--to", args->to, "Target x,y,z [m, base frame], on the surface")->required()->check(Vector3Validator());
  sub->add_option("--mesh", args->mesh, "Reference mesh (.ply) for the non-penetration gate");
  sub->add_option("--out", args->out, "Trajectory CSV (t,x,y,z,vx,vy,vz,nx,ny,nz,gamma); metrics beside it as .json")
      ->required();
  LmdsOptions& l = args->lmds;
  sub->add_option("--kappa", l.kappa, "Speed scaling kappa [m/s] (Eq. 3)")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--v", l.v, "Rotation speed coefficient v [1/m] (Eq. 4)")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--taper-radius", l.taper_radius, "Speed tapers within this distance of the target [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--tool-radius", args->tool_radius,
                  "Tool radius [m]: the centre follows Gamma = tool radius (default: the model's training.tool_radius_m, "
                  "the radius its contacts were taught with; 0 for a depth capture)")
      ->check(NonNegativeNumber());
  sub->add_option("--contact-gain", l.contact_gain, "Contact-keeping gain [1/s] (0 = off)")->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--contact-band", l.contact_band, "Contact-keeping term saturates beyond this [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--max-target-offset", l.max_target_offset, "Refuse a target farther than this off the surface [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  // The default controller's speed of meeting the surface at 10 N (glide run takes its own).
  l.landing_speed = control::ApproachSpeed(control::ControllerOptions{}, 10.0);
  sub->add_option("--landing-speed", l.landing_speed,
                  "Speed toward the surface within the landing band [m/s] (0: off; default: the default controller's "
                  "approach speed at 10 N)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--feed", l.feed,
                  "Tangential speed within the landing band [m/s] (0: off, the paper's kappa); with --region the "
                  "attractor's speed along the coverage path")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--region", args->region,
                  "Polish a region around --to instead of one stroke: disc:R (geodesic radius R [m]), face (the "
                  "trusted face --to lies on), polygon:FILE (CSV u,v in the capture's depth pixels; needs --capture)");
  sub->add_option("--pattern", args->pattern, "Coverage pattern: raster (boustrophedon passes) or spiral")
      ->check(CLI::IsMember({"raster", "spiral"}))
      ->capture_default_str();
  sub->add_option("--footprint-radius", args->coverage.footprint_radius, "The pad's contact radius W [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--stepover", args->coverage.stepover, "Distance between passes [m] (default: the footprint radius)")
      ->check(NonNegativeNumber());
  sub->add_option("--raster-dir", args->raster_dir, "Raster passes along x,y,z (default: the region's longest axis)")
      ->check(Vector3Validator());
  sub->add_option("--retract-height", args->program.retract_height, "Lift at the end of a region's program [m] (0: none)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--cloud", args->cloud,
                  "The fitted cloud (glide perceive's or glide run's cloud.ply): a face region ends where it saw the face");
  sub->add_option("--capture", args->capture, "The capture folder a polygon region is drawn on (camera.json, "
                                               "extrinsics.json)");
  sub->add_option("--landing-band", args->landing_band,
                  "Landing band around the surface [m] (default: the model's held-out RMS, within 0.5-5 mm)")
      ->check(NonNegativeNumber());
  IntegrationOptions& i = args->integration;
  sub->add_option("--time-step", i.time_step, "Integration step [s] (RK4)")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--max-steps", i.max_steps, "Step limit")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--convergence-tolerance", i.convergence_tolerance, "Reached when this close to the target [m]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--max-start-penetration", i.max_start_penetration, "Refuse a start deeper below the surface [m]")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  GateOptions& g = args->gate;
  sub->add_option("--tolerance", g.tolerance, "Gate: deepest penetration accepted [m]")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--search-radius", g.search_radius, "Gate: band whose samples are queried [m] (0 = 2 x tolerance)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
