#include "apps/pipeline/run.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <cmath>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_invoke.h>

#include "apps/pipeline/region_setup.h"
#include "apps/pipeline/run_report.h"
#include "apps/report/field_report.h"
#include "apps/report/html_report.h"
#include "control/contact_surface.h"
#include "control/controller.h"
#include "control/force_metrics.h"
#include "io/atomic_file.h"
#include "apps/pipeline/observed_views.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"
#include "surface/field_model.h"
#include "surface/observed_space.h"
#include "surface/mesh_scene.h"

namespace glide {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

void WriteJson(const fs::path& path, const json& document) {
  WriteFileAtomically(path, [&](std::ostream& s) { s << document.dump(2) << "\n"; });
}

json OptionsJson(const RunOptions& o) { return o.ToJson(); }

// Every metric of the run with its pass/fail threshold (docs/metrics.md).
std::vector<report::MetricRow> RunMetricRows(const json& run, const RunOptions& options,
                                             const report::FieldError& field_error, const FieldMetrics* vs_reference,
                                             const FieldMetrics* vs_truth, const FieldMetrics* vs_truth_unseen) {
  std::vector<report::MetricRow> rows;
  auto add = [&](const std::string& key, const char* description, std::optional<double> threshold, bool upper) {
    const json pointer_value = run.contains(json::json_pointer("/" + key))
                                   ? run.at(json::json_pointer("/" + key))
                                   : json(nullptr);
    report::MetricRow row;
    row.key = key;
    std::replace(row.key.begin(), row.key.end(), '/', '.');
    row.value = pointer_value.is_number() ? pointer_value.get<double>()
                : pointer_value.is_boolean() ? (pointer_value.get<bool>() ? 1.0 : 0.0)
                                             : std::numeric_limits<double>::quiet_NaN();
    row.description = description;
    row.threshold = threshold;
    row.upper_bound = upper;
    rows.push_back(row);
  };
  const report::Thresholds t;
  add("field/support_vectors", "support vectors of the field", std::nullopt, true);
  report::AddFieldErrorRows(rows, "field.", field_error, t);
  if (vs_reference != nullptr) report::AddComparisonRows(rows, "vs_reference", *vs_reference, t);
  if (vs_truth != nullptr) report::AddComparisonRows(rows, "vs_truth", *vs_truth, t);
  if (vs_truth_unseen != nullptr) report::AddComparisonRows(rows, "vs_truth_unseen", *vs_truth_unseen, t);
  add("plan/reached", "the plan reached the target (1 = yes)", 1.0, false);
  add("plan/final_error_m", "distance of the plan's end to the projected target [m]", 1e-3, true);
  add("plan/min_clearance_m", "minimum clearance of the plan to the reference [m]", -options.gate.tolerance, false);
  add("plan/penetration_free", "the non-penetration gate passed (1 = yes)", 1.0, false);
  add("control/force_rms_error_N", "RMS of true - desired force after the transient [N]", 0.5, true);
  add("control/force_max_abs_error_N", "max |true - desired| after the transient [N]", 1.5, true);
  add("control/contact_overshoot_N", "overshoot of the true force at contact [N]", 2.0, true);
  add("control/settle_time_s", "time from contact into the +/-1.5 N band [s]", std::nullopt, true);
  add("control/samples", "ticks after the transient the force statistics are over", std::nullopt, true);
  if (!options.region.empty()) {
    add("coverage/covered_fraction", "share of the region within the footprint of a contact [1]", 0.95, false);
    add("coverage/outside_fraction", "share of the contact samples outside the region [1]", 0.05, true);
    add("coverage/dwell_cv", "coefficient of variation of the dwell per unit area over the region", std::nullopt, true);
    add("region/clipped_fraction", "share of the region outside the trusted surface, left out [1]", std::nullopt, true);
  }
  return rows;
}

int ExitCodeOf(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const SafetyError&) {
    return 3;
  } catch (const InputError&) {
    return 2;
  } catch (const std::invalid_argument&) {
    return 2;
  } catch (...) {
    return 1;
  }
}

}  // namespace

void ValidateRunOptions(const RunOptions& options) {
  if (options.from && !options.from->allFinite()) throw InputError("--from: a non-finite coordinate");
  if (options.to && !options.to->allFinite()) throw InputError("--to: a non-finite coordinate");
  if (options.tool_radius && !(std::isfinite(*options.tool_radius) && *options.tool_radius >= 0.0)) {
    throw InputError(fmt::format("--tool-radius: {} m; expected a finite value >= 0", *options.tool_radius));
  }
  options.points.Validate();
  options.perception.Validate();
  ValidateFitOptions(options.fit);
  ValidateLmdsOptions(options.lmds);
  ValidateIntegrationOptions(options.integration);
  GateOptions gate = options.gate;
  gate.tool_radius = options.lmds.tool_radius;
  ValidateGateOptions(gate);
  if (!(std::isfinite(options.loop.desired_force) && options.loop.desired_force > 0.0)) {
    throw InputError(fmt::format("--desired-force {}: expected a force > 0 [N]", options.loop.desired_force));
  }
  control::ValidateHold(options.loop.hold_time, "--hold");
  if (!options.region.empty()) {
    (void)ParseRegion(options.region, "--region");
    options.coverage.Validate();
    options.program.Validate();
  }
  const control::ForceController check(options.controller);  // the gains, the period, their stability
  (void)check;
}

const std::vector<std::string>& RunOutputFiles() {
  static const std::vector<std::string> files = {
      "cloud.ply",  "field.model", "reconstruction.ply", "metrics.json", "trajectory.csv", "trajectory.rejected.csv",
      "trajectory.json", "force.csv", "force.json", "report.html", "run.json"};
  return files;
}

namespace {

// Refuses a start or target the planner would refuse, right after the fit, with the nearest
// point that would do in the message: the trusted surface point nearest the target, and the
// start above the surface point nearest the start. Keeps the planner's own error type
// (SafetyError for unknown space).
void CheckRunPoints(const DistanceField& field, const SurfaceCloud& cloud, const RunPointsOptions& points,
                    const LmdsOptions& lmds_options, const IntegrationOptions& integration, const Eigen::Vector3d& from,
                    const Eigen::Vector3d& to) {
  const auto refuse = [](const Error& e, const std::string& suggestion) {
    const std::string message = fmt::format("{}; {}", e.what(), suggestion);
    if (dynamic_cast<const SafetyError*>(&e) != nullptr) throw SafetyError(message);
    throw InputError(message);
  };
  const auto point = [](const Eigen::Vector3d& x) { return fmt::format("{:.4f},{:.4f},{:.4f}", x.x(), x.y(), x.z()); };
  std::unique_ptr<Lmds<DistanceField>> lmds;
  try {
    lmds = std::make_unique<Lmds<DistanceField>>(field, to, lmds_options);
  } catch (const Error& e) {
    const std::optional<Eigen::Vector3d> nearest = NearestTrustedSurfacePoint(field, cloud, to, points);
    refuse(e, nearest ? fmt::format("the nearest point of the trusted surface is --to {}", point(*nearest))
                      : std::string("the field has no trusted surface near it"));
  }
  try {
    (void)internal::CheckStart(*lmds, from, integration);
  } catch (const Error& e) {
    const std::optional<Eigen::Vector3d> foot = NearestTrustedSurfacePoint(field, cloud, from, points);
    const std::optional<Eigen::Vector3d> start =
        foot ? StartAbove(field, *foot, points.height_m, lmds_options.tool_radius) : std::nullopt;
    refuse(e, start ? fmt::format("a start {:.0f} mm above the nearest point of the trusted surface is --from {}",
                                  points.height_m * 1e3, point(*start))
                    : std::string("no start above the trusted surface near it lies in space the capture saw"));
  }
}

}  // namespace

RunResult RunEndToEnd(const fs::path& capture_dir, const fs::path& out, const RunOptions& options) {
  std::error_code error;
  if (fs::exists(out, error)) {
    if (!fs::is_directory(out, error)) {
      throw InputError(fmt::format("{}: exists and is not a folder (expected an output folder)", out.string()));
    }
    if (!fs::is_empty(out, error) && !options.overwrite) {
      throw InputError(fmt::format("{}: output folder is not empty (pass --overwrite to replace a run's files)", out.string()));
    }
  }
  fs::create_directories(out, error);
  if (error) throw InputError(fmt::format("{}: cannot create the output folder: {}", out.string(), error.message()));
  for (const auto& name : RunOutputFiles()) fs::remove(out / name, error);

  RunResult result;
  json& run = result.run;
  run["ok"] = false;
  run["failed_stage"] = nullptr;
  run["capture"] = fs::absolute(capture_dir).string();
  run["timings_s"] = json::object();
  json seeds = {{"fit", options.fit.seed}, {"sensor", options.simulation.sensor.seed}};

  // Values handed from stage to stage. Taught contacts fill `capture` with their folder's
  // scene.json, the contacts and the --truth mesh (no depth frame).
  const bool contacts_input = fs::is_regular_file(capture_dir) && LooksLikeContactsCsv(capture_dir);
  const fs::path scene_dir = contacts_input ? capture_dir.parent_path() : capture_dir;
  LmdsOptions lmds_options = options.lmds;
  Capture capture;
  PerceptionResult perceived;
  std::optional<FieldFit> fit;
  std::optional<Reconstruction> reconstruction;
  std::unique_ptr<MeshScene> reference_scene;
  std::unique_ptr<MeshScene> truth_scene;
  std::unique_ptr<Lmds<DistanceField>> lmds;
  std::optional<FieldMetrics> vs_reference;
  std::optional<FieldMetrics> vs_truth;
  std::optional<FieldMetrics> vs_truth_unseen;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  report::FieldError field_error{kNaN, kNaN, kNaN};  // NaN (fails its threshold) until the fit ran
  json metrics_file;                                 // metrics.json once the validate stage wrote it
  Eigen::AlignedBox3d box;
  Eigen::Vector3d from = Eigen::Vector3d::Zero(), to = Eigen::Vector3d::Zero();
  PlannedTrajectory plan;
  std::optional<RegionProgram> region;
  CoverageOptions coverage_options = options.coverage;
  std::optional<CoverageMetrics> coverage;
  GateReport gate;
  ClosedLoopResult loop;
  // The verdict over every thresholded metric so far (a missing one fails).
  const auto judge = [&] {
    return report::JudgeMetrics(RunMetricRows(run, options, field_error, vs_reference ? &*vs_reference : nullptr,
                                              vs_truth ? &*vs_truth : nullptr,
                                              vs_truth_unseen ? &*vs_truth_unseen : nullptr));
  };

  // report.html: what the stages produced, also for a run that failed after the fit (the
  // verdict and the failing stage first, then every plot whose data exists).
  const auto write_report = [&] {
    report::HtmlReport page;
    page.title = fmt::format("glide run: {}", capture_dir.filename().string());
    page.notes.push_back("Verdict " + judge().Summary() + " (thresholds: docs/metrics.md).");
    if (!result.failed_stage.empty()) {
      page.notes.push_back(fmt::format("The run failed at the {} stage: {}", result.failed_stage, result.error));
    }
    if (run.contains("points")) {
      page.notes.push_back(fmt::format("From x0 = ({:.3f}, {:.3f}, {:.3f}) to x* = ({:.3f}, {:.3f}, {:.3f}) m.", from.x(),
                                       from.y(), from.z(), to.x(), to.y(), to.z()));
    }
    page.metrics = RunMetricRows(run, options, field_error, vs_reference ? &*vs_reference : nullptr,
                                 vs_truth ? &*vs_truth : nullptr, vs_truth_unseen ? &*vs_truth_unseen : nullptr);
    if (contacts_input && !truth_scene) {
      page.notes.push_back("Taught contacts without --truth: there is no reference surface, so the field is not "
                           "validated, the plan is not checked by the non-penetration gate, and the contact is "
                           "simulated on the field's own zero set.");
    }
    if (!contacts_input) {
      page.plots.push_back(DepthFramePlot(capture.views.empty() ? capture.frames.front() : capture.views.front().frames.front()));
    }
    if (box.isEmpty()) box = MetricsBox(perceived.cloud, fit->field, 0.01);  // a run that failed before validate
    const TriangleMesh* truth = capture.truth ? &*capture.truth : nullptr;
    const TriangleMesh* reconstructed = reconstruction ? &reconstruction->mesh : nullptr;
    for (auto& plot : report::FieldPlots(fit->field, perceived.cloud, reconstructed, truth,
                                         vs_reference ? &*vs_reference : nullptr, vs_truth ? &*vs_truth : nullptr, box)) {
      page.plots.push_back(std::move(plot));
    }
    if (lmds) page.plots.push_back(FieldSlicePlot(*lmds, plan.samples, from));
    if (!plan.samples.empty() && (truth != nullptr || reconstructed != nullptr)) {
      page.plots.push_back(TrajectoryPlot(truth != nullptr ? *truth : *reconstructed, plan.samples, loop.ticks));
    }
    if (coverage) page.plots.push_back(CoveragePlot(*coverage, loop.ticks));
    if (!loop.ticks.empty()) page.plots.push_back(ForcePlot(loop.ticks, 1.5));
    report::WriteHtmlReport(out / "report.html", page);
  };

  const std::vector<std::pair<std::string, std::function<void()>>> stages = {
      {"perceive",
       [&] {
         if (contacts_input) {
           capture.folder = scene_dir;
           capture.contacts = ReadContactsCsv(capture_dir);
           capture.scene = ReadSceneJson(scene_dir);
           if (options.truth) capture.truth = ReadMeshPly(*options.truth);
           // The tool radius is part of the taught data: the contacts are the tool's centre.
           lmds_options.tool_radius = TaughtToolRadius(capture.scene, scene_dir, options.tool_radius);
           if (lmds_options.tool_radius == 0.0) {
             spdlog::warn("run: taught contacts with tool radius 0: the contacts are taken as surface points (give "
                          "--tool-radius when they are a ball tool's centre)");
           }
           PerceptionOptions perception = options.perception;
           perception.tool_radius = lmds_options.tool_radius;
           perceived = PerceiveContacts(*capture.contacts, perception);
         } else {
           if (options.tool_radius) lmds_options.tool_radius = *options.tool_radius;
           capture = ReadCapture(capture_dir);
           perceived = PerceiveCapture(capture, options.perception);
         }
         run["input"] = contacts_input ? "taught contacts" : "depth capture";
         run["tool_radius_m"] = lmds_options.tool_radius;
         WriteCloud(out / "cloud.ply", perceived.cloud);
         json counts = json::object();
         for (const auto& s : perceived.stages) counts[s.stage] = s.kept;
         run["perception"] = {{"points", perceived.cloud.size()}, {"stages", counts}};
         if (perceived.fusion) run["perception"]["fusion"] = perceived.fusion->ToJson();
         if (!perceived.views.empty()) {
           json views = json::array();
           for (const PerceivedView& v : perceived.views) views.push_back(v.ToJson());
           run["perception"]["views"] = std::move(views);
         }
       }},
      {"fit",
       [&] {
         fit = FitDistanceField(perceived.cloud, options.fit,
                                (contacts_input ? capture_dir : CaptureDepthPath(capture_dir)).string());
         fit->options["tool_radius_m"] = lmds_options.tool_radius;  // recorded in the model file
         AttachCaptureObservedSpace(fit->field, perceived, fit->stats.scale.noise, contacts_input ? nullptr : &capture);
         WriteFieldModel(out / "field.model", *fit);
         field_error = report::FieldErrorOf(fit->stats.validation.rms_m, fit->stats.scale.noise);
         // The contact transition: the plan lands within the field's error band no faster
         // than the controller meets the surface.
         lmds_options = WithLanding(lmds_options, options.controller, options.loop.desired_force,
                                    field_error.heldout_rms_raw_m);
         run["field"] = {{"support_vectors", fit->stats.support_vectors},
                         {"fit_s", fit->stats.fit_time_s},
                         {"total_s", fit->stats.total_time_s},
                         {"validation_rms_m", field_error.validation_rms_m},
                         {"heldout_rms_raw_m", field_error.heldout_rms_raw_m},
                         {"noise_estimate_m", field_error.noise_estimate_m},
                         {"sigma_m", fit->params.sigma},
                         {"C", fit->params.C},
                         {"epsilon_m", fit->params.epsilon}};
       }},
      {"points",
       [&] {
         // x0 and x*: given, recorded by the capture, or chosen from the data.
         const auto recorded = [&](const char* key) -> std::optional<Eigen::Vector3d> {
           if (!capture.scene || !capture.scene->contains("details")) return std::nullopt;
           const json& details = capture.scene->at("details");
           if (!details.is_object() || !details.contains(key)) return std::nullopt;
           const json& v = details.at(key);
           if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number()) {
             throw InputError(fmt::format("{}: details.{} must be 3 numbers", (scene_dir / "scene.json").string(), key));
           }
           return Eigen::Vector3d(v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
         };
         const auto source_of = [](bool given, bool was_recorded) {
           return given ? "given" : was_recorded ? "scene.json" : "chosen";
         };
         const std::optional<Eigen::Vector3d> recorded_to = recorded("paper_target_m");
         const std::optional<Eigen::Vector3d> recorded_from = recorded("paper_start_m");
         RunPointsOptions choose = options.points;
         choose.tool_radius_m = lmds_options.tool_radius;
         RunPoints chosen;
         json points = json::object();
         if (options.to || recorded_to) {
           to = options.to ? *options.to : *recorded_to;
           chosen.target = to;
         } else {
           chosen = ChooseTarget(fit->field, perceived.cloud, choose);
           to = chosen.target;
           points["target_inset_m"] = chosen.target_inset_m;
         }
         if (options.from || recorded_from) {
           from = options.from ? *options.from : *recorded_from;
         } else {
           ChooseStart(fit->field, perceived.cloud, choose, chosen);
           from = chosen.start;
           points["start_lateral_m"] = chosen.start_lateral_m;
         }
         points["from_m"] = Vec(from);
         points["to_m"] = Vec(to);
         points["from_source"] = source_of(options.from.has_value(), recorded_from.has_value());
         points["to_source"] = source_of(options.to.has_value(), recorded_to.has_value());
         run["points"] = points;
         CheckRunPoints(fit->field, perceived.cloud, choose, lmds_options, options.integration, from, to);
         spdlog::info("run: x0 = ({:.4f}, {:.4f}, {:.4f}) m ({}), x* = ({:.4f}, {:.4f}, {:.4f}) m ({})", from.x(), from.y(),
                      from.z(), points["from_source"].get<std::string>(), to.x(), to.y(), to.z(),
                      points["to_source"].get<std::string>());
       }},
      {"reconstruct",
       [&] {
         if (capture.truth) truth_scene = std::make_unique<MeshScene>(*capture.truth);
         if (contacts_input) {
           // Taught contacts are too sparse to reconstruct: the reference is the truth when given.
           run["reference"] = {{"kind", capture.truth ? "truth" : "none"},
                               {"triangles", capture.truth ? capture.truth->triangles.cols() : 0}};
           return;
         }
         reconstruction = ReconstructSurface(perceived.cloud, options.reconstruction);
         WriteMeshPly(out / "reconstruction.ply", reconstruction->mesh);
         reference_scene = std::make_unique<MeshScene>(reconstruction->mesh);
         run["reference"] = {{"kind", "reconstruction"}, {"triangles", reconstruction->mesh.triangles.cols()}};
       }},
      {"validate",
       [&] {
         box = MetricsBox(perceived.cloud, fit->field, 0.01);
         const MeshScene* reference = reference_scene ? reference_scene.get() : truth_scene.get();
         // One zero set for every reference (none without one).
         const TriangleMesh zero_set =
             reference != nullptr ? MetricsZeroSet(fit->field, box, options.metrics) : TriangleMesh{};
         FieldMetricsOptions unseen = options.metrics;
         unseen.part = MeasuredPart::kUnseen;
         // The comparisons are independent: side by side. Taught contacts with a truth have the
         // truth as their reference: measured once.
         const bool truth_is_reference = truth_scene && reference == truth_scene.get();
         tbb::parallel_invoke(
             [&] {
               if (reference != nullptr) {
                 vs_reference =
                     ComputeFieldMetrics(fit->field, *reference, box, options.metrics, "reference", &zero_set);
               }
             },
             [&] {
               if (truth_scene && !truth_is_reference) {
                 vs_truth = ComputeFieldMetrics(fit->field, *truth_scene, box, options.metrics, "truth", &zero_set);
               }
             },
             [&] {
               if (truth_scene) vs_truth_unseen = ComputeFieldMetrics(fit->field, *truth_scene, box, unseen, "truth");
             });
         if (truth_is_reference) vs_truth = vs_reference;
         if (vs_reference) {
           run["vs_reference"] = report::ComparisonJson(*vs_reference);
         } else {
           run["vs_reference"] = nullptr;
           spdlog::warn("run: taught contacts without --truth: the field is not validated against any reference");
         }
         if (truth_scene) {
           run["vs_truth"] = report::ComparisonJson(*vs_truth);
           run["vs_truth_unseen"] = report::ComparisonJson(*vs_truth_unseen);
         }
         json metrics = {{"field", run["field"]}, {"reference", run["reference"]}, {"vs_reference", run["vs_reference"]}};
         for (const char* key : {"vs_truth", "vs_truth_unseen"}) {
           if (run.contains(key)) metrics[key] = run[key];
         }
         metrics["provenance"] = Provenance(OptionsJson(options), seeds);
         WriteJson(out / "metrics.json", metrics);
         metrics_file = metrics;
       }},
      {"plan",
       [&] {
         if (!options.region.empty()) {
           RegionSpec spec = ResolveRegion(options.region, "--region",
                                           contacts_input ? std::nullopt : std::optional<fs::path>(capture_dir),
                                           lmds_options.tool_radius);
           if (spec.kind == RegionKind::kFace) {
             RunPointsOptions face = options.points;
             face.tool_radius_m = lmds_options.tool_radius;
             RestrictToSeenFace(spec, SeenFacePoints(perceived.cloud, face), lmds_options.tool_radius);
           }
           coverage_options.tool_radius = lmds_options.tool_radius;
           region = PlanRegion(fit->field, to, spec, coverage_options);
           run["region"] = RegionJson(*region, coverage_options);
           lmds_options = ProgramLmdsOptions(lmds_options, options.program);
           // Without --from a region starts above its first point, landing where the polishing
           // starts (landing elsewhere would polish the way there, outside the region), when that
           // start and the descent from it lie in space the capture saw to be free; else at x0.
           bool planned = false;
           if (!options.from) {
             const Eigen::Vector3d& first = region->path.points.front();
             const std::optional<Eigen::Vector3d> above =
                 StartAbove(fit->field, first, options.points.height_m, lmds_options.tool_radius);
             try {
               if (!above) throw Error("no free space the capture saw above it");
               lmds = std::make_unique<Lmds<DistanceField>>(fit->field, first, lmds_options);
               PlannedTrajectory above_plan =
                   IntegrateProgram(*lmds, *above, region->path, options.program, options.integration);
               if (!above_plan.reached) {
                 throw Error(fmt::format("the plan from there stopped ({})", StopReasonName(above_plan.stop)));
               }
               plan = std::move(above_plan);
               planned = true;
               from = *above;
               run["points"]["from_m"] = Vec(from);
               run["points"]["from_source"] = "region";
               run["points"].erase("start_lateral_m");
               spdlog::info("run: x0 = ({:.4f}, {:.4f}, {:.4f}) m, above the region's first point", from.x(), from.y(),
                            from.z());
             } catch (const Error& e) {  // no free start above it, or the descent from there stopped
               spdlog::info("run: the region starts from x0: not above its first point ({})", e.what());
             }
           }
           if (!planned) {
             lmds = std::make_unique<Lmds<DistanceField>>(fit->field, region->path.points.front(), lmds_options);
             plan = IntegrateProgram(*lmds, from, region->path, options.program, options.integration);
           }
         } else {
           lmds = std::make_unique<Lmds<DistanceField>>(fit->field, to, lmds_options);
           plan = IntegrateTrajectory(*lmds, from, options.integration);
         }
         run["plan"] = {{"reached", plan.reached},
                        {"tool_radius_m", lmds_options.tool_radius},
                        {"stop", StopReasonName(plan.stop)},
                        {"final_error_m", plan.final_error_m},
                        {"steps", plan.steps},
                        {"duration_s", plan.duration_s},
                        {"path_length_m", plan.path_length_m},
                        {"target", Vec(plan.target)}};
         const bool into_unknown =
             plan.stop == StopReason::kLeftTrustedRegion && fit->field.Space(plan.refused_step) == FieldSpace::kUnknown;
         if (into_unknown || !plan.reached) {
           // A refused plan is kept for inspection under a name that says so, never as trajectory.csv.
           WriteTrajectoryCsv(out / "trajectory.rejected.csv", plan.samples);
           run["plan"]["rejected_trajectory"] = "trajectory.rejected.csv";
         }
         if (into_unknown) internal::RefuseUnknownSpace("the plan's next step", plan.refused_step);
         if (!plan.reached) {
           throw Error(fmt::format("the plan stopped ({}) {:.4f} m from the target", StopReasonName(plan.stop),
                                   plan.final_error_m));
         }
       }},
      {"gate",
       [&] {
         const MeshScene* reference = reference_scene ? reference_scene.get() : truth_scene.get();
         if (reference == nullptr) {
           // Nothing to check the plan against: it is kept, and the verdict fails the gate's rows.
           spdlog::warn("run: no reference surface: the plan is not checked by the non-penetration gate");
           run["plan"]["min_clearance_m"] = nullptr;
           run["plan"]["penetration_free"] = nullptr;
           WriteTrajectoryCsv(out / "trajectory.csv", plan.samples);
           json plan_json = run["plan"];
           plan_json["provenance"] = Provenance(OptionsJson(options), seeds);
           WriteJson(out / "trajectory.json", plan_json);
           return;
         }
         GateOptions gate_options = options.gate;
         gate_options.tool_radius = lmds_options.tool_radius;
         gate = CheckPenetration(*reference, plan.samples, gate_options);
         run["plan"]["min_clearance_m"] = gate.min_clearance_m;
         run["plan"]["penetration_free"] = gate.penetration_free;
         json plan_json = run["plan"];
         plan_json["provenance"] = Provenance(OptionsJson(options), seeds);
         if (!gate.penetration_free) {
           plan_json["rejected_trajectory"] = run["plan"]["rejected_trajectory"] = "trajectory.rejected.csv";
           WriteTrajectoryCsv(out / "trajectory.rejected.csv", plan.samples);
         } else {
           WriteTrajectoryCsv(out / "trajectory.csv", plan.samples);
         }
         WriteJson(out / "trajectory.json", plan_json);
         RequirePenetrationFree(gate, "planned trajectory");
       }},
      {"control",
       [&] {
         // The contact is simulated on the workpiece's own geometry when the capture has it, else
         // on the reconstruction, else (taught contacts without a truth) on the field's zero set.
         std::unique_ptr<MeshScene> zero_set_scene;
         if (!truth_scene && !reference_scene) {
           zero_set_scene = std::make_unique<MeshScene>(ExtractZeroSet(fit->field, box, 0.001), "the field's zero set");
         }
         const MeshScene& surface_scene = truth_scene ? *truth_scene : reference_scene ? *reference_scene : *zero_set_scene;
         control::MeshContactSurface surface(surface_scene);
         control::SimulationOptions simulation = options.simulation;
         simulation.environment.tool_radius = lmds_options.tool_radius;
         control::ContactSimulation sim(surface, options.controller, simulation);
         loop = region ? RunClosedLoop(fit->field, region->path, lmds_options, sim, from, options.program, options.loop)
                       : RunClosedLoop(fit->field, to, lmds_options, sim, from, options.loop);
         control::WriteForceLogCsv(out / "force.csv", loop.ticks);
         const control::ForceMetrics metrics = control::ComputeForceMetrics(loop.ticks);
         json control_json = control::MetricsJson(metrics);
         control_json["controller"] = std::string(control::ControllerName(options.controller.kind));
         control_json["period_s"] = options.controller.period;
         control_json["surface"] = truth_scene ? "truth" : reference_scene ? "reconstruction" : "zero set";
         control_json["reached"] = loop.reached;
         control_json["retracted"] = loop.retracted;
         control_json["final_error_m"] = loop.final_error_m;
         control_json["hold_s"] = options.loop.hold_time;
         run["control"] = control_json;
         json file = control_json;
         file["provenance"] = Provenance(OptionsJson(options), seeds);
         WriteJson(out / "force.json", file);
         if (region) {
           // Coverage on the truth when there is one, else on the reference the run validated against.
           std::vector<Eigen::Vector3d> touching;
           for (const auto& tick : loop.ticks) {
             if (tick.f_true > 0.0) touching.push_back(tick.position);
           }
           if (!touching.empty()) {
             Eigen::Matrix3Xd c(3, static_cast<Eigen::Index>(touching.size()));
             for (std::size_t k = 0; k < touching.size(); ++k) c.col(static_cast<Eigen::Index>(k)) = touching[k];
             CoverageMetricsOptions measure;
             measure.footprint_radius = coverage_options.footprint_radius;
             measure.tool_radius = lmds_options.tool_radius;
             measure.seen = [&](const Eigen::Vector3d& x) { return fit->field.Space(x) == FieldSpace::kTrusted; };
             measure.planned = PlannedContacts(plan.samples);
             coverage = MeasureCoverage(surface_scene, region->region, c,
                                        std::vector<double>(touching.size(), options.controller.period), measure);
             run["coverage"] = CoverageJson(*coverage);
             run["coverage"]["surface"] = control_json["surface"];
           } else {
             run["coverage"] = {{"covered_fraction", nullptr}, {"outside_fraction", nullptr}, {"contact_samples", 0}};
           }
         }
         if (loop.retracted) throw SafetyError("the force controller retracted during the closed loop (see force.csv)");
         if (!loop.reached) throw Error("the closed loop did not reach the target in time");
         // The run is the force experiment: without a steady state to measure it is not ok.
         if (!metrics.HasSteadyState()) throw Error(control::NullMetricsReason(metrics));
       }},
      {"report",
       [&] {
         write_report();
         run["report"] = "report.html";
       }},
  };

  for (const auto& [name, stage] : stages) {
    const auto start = std::chrono::steady_clock::now();
    try {
      spdlog::info("run: {}", name);
      stage();
    } catch (const std::exception& e) {
      result.failed_stage = name;
      result.error = e.what();
      result.exit_code = ExitCodeOf(std::current_exception());
    }
    run["timings_s"][name] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!result.failed_stage.empty()) break;
  }
  result.ok = result.failed_stage.empty();
  run["ok"] = result.ok;
  if (!result.ok) {
    run["failed_stage"] = result.failed_stage;
    run["error"] = result.error;
    // A run that failed after the fit still reports what it has: the field, and what the
    // stages before the failure produced.
    if (fit && result.failed_stage != "report") {
      try {
        write_report();
        run["report"] = "report.html";
      } catch (const std::exception& e) {
        spdlog::warn("run: the failed run's report could not be written: {}", e.what());
      }
    }
  }
  const report::Verdict verdict = judge();
  result.verdict = verdict.Summary();
  result.all_pass = result.ok && verdict.AllPass();
  run["pass"] = verdict.pass;
  run["all_pass"] = result.all_pass;
  run["verdict"] = result.verdict;
  run["provenance"] = Provenance(OptionsJson(options), seeds);
  WriteJson(out / "run.json", run);
  if (!metrics_file.is_null()) {
    metrics_file["pass"] = verdict.pass;
    metrics_file["all_pass"] = result.all_pass;
    WriteJson(out / "metrics.json", metrics_file);
  }
  return result;
}

}  // namespace glide
