#pragma once
// The end-to-end run from a depth capture (`glide run`, docs/cli.md): perception, fit,
// reconstruction and validation, plan, non-penetration gate, closed-loop control
// simulation, report. Each stage's output lands in the run folder as it is produced; a
// failing stage stops the run and run.json names it.

#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "apps/pipeline/closed_loop.h"
#include "control/contact_simulation.h"
#include "control/controller.h"
#include "perception/perception.h"
#include "planning/coverage.h"
#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/program.h"
#include "planning/run_points.h"
#include "planning/trajectory.h"
#include "surface/field_metrics.h"
#include "surface/reconstruction.h"
#include "surface/svr_fit.h"

namespace glide {

/// The start and target of the paper's experiment (its Section 4), base frame [m].
inline const Eigen::Vector3d kPaperStart{0.356, -0.100, 0.37};
inline const Eigen::Vector3d kPaperTarget{0.356, 0.040, 0.315};

/// The planner's options for a learned field: the fast path evaluates Gamma in float
/// (error up to 1e-5 of sum |a_i|, tens of micrometres with thousands of support vectors),
/// so the target projection accepts 0.1 mm, the integration's convergence tolerance,
/// instead of LmdsOptions' 0.1 um.
inline LmdsOptions RunLmdsDefaults() {
  LmdsOptions options;
  options.projection_tolerance = 1e-4;
  return options;
}

struct RunOptions {
  // x0 and x* [m]. Unset: the capture's recorded points (scene.json `details.paper_start_m`,
  // `details.paper_target_m`: the bundled mirror records the paper's), else chosen from the
  // data after the fit (planning/run_points.h).
  std::optional<Eigen::Vector3d> from;
  std::optional<Eigen::Vector3d> to;
  RunPointsOptions points;  // how unset points are chosen (tool_radius_m: the run's tool radius)
  // The tool radius [m] (given: --tool-radius). Unset: taught contacts take their capture
  // folder's scene.json `tool_radius_m` (0 with a warning when it has none), a depth capture
  // lmds.tool_radius. A given radius that contradicts scene.json's is an error.
  std::optional<double> tool_radius;
  // Taught contacts: the truth mesh to validate, gate and simulate against (a depth capture
  // takes its own truth.ply). Without one the field is not validated, the plan not gated, and
  // the contact simulated on the field's own zero set.
  std::optional<std::filesystem::path> truth;
  bool overwrite = false;              // allow a non-empty output folder
  PerceptionOptions perception;
  FitOptions fit;
  ReconstructionOptions reconstruction;
  FieldMetricsOptions metrics;
  LmdsOptions lmds = RunLmdsDefaults();
  IntegrationOptions integration;
  GateOptions gate;
  control::ControllerOptions controller;
  control::SimulationOptions simulation;
  ClosedLoopOptions loop;
  // A region to polish around x* (`disc:R`, `face`, `polygon:FILE`; planning/coverage.h)
  // instead of the stroke from x0 to x*; empty: the stroke.
  std::string region;
  CoverageOptions coverage;  // tool_radius: the run's
  ProgramOptions program;

  /// The options as the run's files record them (`provenance.options` of run.json,
  /// metrics.json, trajectory.json, force.json): every field under its own name (`from`,
  /// `to`, `tool_radius_m` and `truth` null when unset), each nested struct as its own
  /// ToJson gives it. Beside those, the keys run.json held before the nested records were
  /// whole stay for its readers: perception `voxel_size_m` and `plane_distance_m`, lmds
  /// `kappa` and `v`, simulation `stiffness_N_per_m`, `noise_N` and `seed`.
  [[nodiscard]] nlohmann::json ToJson() const;
};

struct RunResult {
  bool ok = false;
  std::string failed_stage;  // empty when ok
  std::string error;         // the failing stage's reason
  int exit_code = 0;         // 0 ok, 1 runtime failure, 2 bad input, 3 a safety gate refused
  bool all_pass = false;     // ok, and every thresholded metric passed (run.json all_pass)
  std::string verdict;       // "PASS: 21 of 21 thresholded metrics pass" or "FAIL: ..." (report::Verdict)
  nlohmann::json run;        // what run.json holds
};

/// Checks every option (perception, fit, planner, integration, gate, controller and its
/// stability, simulation, closed loop) before anything is read. @throws InputError.
void ValidateRunOptions(const RunOptions& options);

/// The files a run writes into its folder (and removes first when overwriting).
const std::vector<std::string>& RunOutputFiles();

/// Runs every stage on `capture`, a capture folder or a taught-contacts CSV, into `out`. Never throws for a stage
/// failure (it is reported in the result and run.json); throws InputError before starting
/// if `out` is a non-empty folder and !options.overwrite, or not a folder.
RunResult RunEndToEnd(const std::filesystem::path& capture, const std::filesystem::path& out,
                      const RunOptions& options = {});

}  // namespace glide
