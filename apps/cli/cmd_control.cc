// `glide control --traj TRAJ.csv --surface MESH.ply --out FORCE.csv`: replays a planned
// trajectory on the simulated contact (control/contact_simulation.h) with one of the four
// force controllers, holds the press at its last point for --hold seconds, and writes the
// force log and FORCE.json (docs/method.md, section 3; docs/cli.md).

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "control/contact_simulation.h"
#include "control/force_metrics.h"
#include "control/stability.h"
#include "io/atomic_file.h"
#include "io/capture.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"

namespace glide::cli {
namespace {

struct ControlArgs {
  std::string traj, surface, out, controller = "iaac";
  double period = 0.008;
  double desired_force = 10.0;
  double hold = control::kDefaultHoldS;
  double m = control::DefaultGains().m(2);
  double b = control::DefaultGains().b(2);
  double k = control::DefaultGains().k(2);
  double ki = control::DefaultGains().ki(2);
  double ke = 5000.0;
  std::string ke_range;
  double unresolved_slope = control::ContactOptions{}.unresolved_slope;
  double noise = 0.3;
  double bias = 0.0;
  double friction = 0.0;
  std::optional<double> tool_radius;  // unset: the plan's tool_radius_m (TRAJ.json beside it), else 0
  double robot_lag = 0.0;
  int robot_delay = 0;
  std::uint64_t seed = 1;
};

// The tool_radius_m of the plan summary beside `traj` (TRAJ.json), if there is one.
std::optional<double> PlannedToolRadius(const std::string& traj) {
  const std::filesystem::path summary = std::filesystem::path(traj).replace_extension(".json");
  if (!std::filesystem::is_regular_file(summary)) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(summary), nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    spdlog::warn("control: {} is not a JSON object: the plan's tool radius is not known from it", summary.string());
    return std::nullopt;
  }
  return RecordedToolRadius(j, summary.string() + ": tool_radius_m");
}

void Run(const ControlArgs& args) {
  using namespace glide::control;
  if (!(args.period > 0.0)) throw InputError(fmt::format("--period {}: expected a period > 0 [s]", args.period));
  ValidateHold(args.hold, "--hold");
  if (args.out.empty() || std::filesystem::path(args.out).extension() != ".csv") {
    throw InputError(fmt::format("--out {}: expected a .csv file name (FORCE.json is written beside it)", args.out));
  }
  ControllerOptions controller;
  NamingOption("--controller", [&] { controller.kind = ParseControllerKind(args.controller); });
  controller.period = args.period;
  controller.gains.m(2) = args.m;
  controller.gains.b(2) = args.b;
  controller.gains.k(2) = args.k;
  controller.gains.ki(2) = args.ki;
  controller.contact.unresolved_slope = args.unresolved_slope;
  SimulationOptions simulation;
  simulation.environment.stiffness = args.ke;
  simulation.environment.friction = args.friction;
  simulation.environment.tool_radius = args.tool_radius.value_or(0.0);
  simulation.robot.lag = args.robot_lag;
  simulation.robot.delay_cycles = args.robot_delay;
  simulation.sensor.noise_std = args.noise;
  simulation.sensor.bias(2) = args.bias;
  simulation.sensor.seed = args.seed;
  controller.plant = PlantOf(simulation);
  if (!args.ke_range.empty()) {
    const std::vector<double> range =
        ParseNumbers(args.ke_range, "--ke-range", 2, "MIN,MAX in N/m", "two numbers MIN,MAX [N/m]");
    if (!(range[0] > 0.0 && range[0] <= range[1])) {
      throw InputError(fmt::format("--ke-range {}: expected MIN,MAX [N/m] with 0 < MIN <= MAX", args.ke_range));
    }
    controller.plant.stiffness_min = range[0];
    controller.plant.stiffness_max = range[1];
  }
  // Validates everything (gains against the stability bound) before reading any file.
  const ForceController check(controller);
  const StabilityReport stability = AnalyzeStability(controller);

  const std::vector<TrajectorySample> trajectory = ReadTrajectoryCsv(args.traj);
  ValidateTrajectory(trajectory, args.traj);
  // The tool radius the plan was made for (glide plan and glide run record it beside the
  // CSV): the trajectory's gamma is the height of that tool's centre.
  const std::optional<double> planned = PlannedToolRadius(args.traj);
  if (args.tool_radius && planned && std::abs(*args.tool_radius - *planned) > 1e-9) {
    throw InputError(fmt::format("--tool-radius {} m contradicts the plan's tool_radius_m = {} m ({})", *args.tool_radius,
                                 *planned, std::filesystem::path(args.traj).replace_extension(".json").string()));
  }
  simulation.environment.tool_radius = args.tool_radius ? *args.tool_radius : planned.value_or(0.0);
  const TriangleMesh mesh = ReadMeshPly(args.surface);
  const MeshContactSurface surface(mesh);
  spdlog::info("control: {} on {} ({} triangles), {} trajectory samples, T = {} s", args.controller, args.surface,
               mesh.triangles.cols(), trajectory.size(), args.period);

  const std::vector<SimulationTick> log =
      ReplayTrajectory(trajectory, surface, controller, simulation, args.desired_force, args.hold);
  const ForceMetrics metrics = ComputeForceMetrics(log);

  nlohmann::json report = MetricsJson(metrics);
  report["controller"] = args.controller;
  report["period_s"] = args.period;
  report["stable_bound_ki"] = std::min(stability.continuous_bound_ki, stability.discrete_bound_ki);
  report["stability"] = {{"continuous_bound_ki", stability.continuous_bound_ki},
                         {"discrete_bound_ki", stability.discrete_bound_ki},
                         {"spectral_radius", stability.spectral_radius}};
  report["desired_force_N"] = args.desired_force;
  report["hold_s"] = args.hold;
  const nlohmann::json options = {{"traj", args.traj},       {"surface", args.surface},
                                  {"controller", args.controller}, {"period", args.period},
                                  {"desired_force", args.desired_force}, {"hold", args.hold},
                                  {"m", args.m},
                                  {"b", args.b},             {"k", args.k},
                                  {"ki", args.ki},           {"ke", args.ke},
                                  {"ke_range", {controller.plant.stiffness_min, controller.plant.stiffness_max}},
                                  {"unresolved_slope", args.unresolved_slope},
                                  {"noise", args.noise},     {"bias", args.bias},
                                  {"friction", args.friction}, {"tool_radius", simulation.environment.tool_radius},
                                  {"robot_lag", args.robot_lag}, {"robot_delay", args.robot_delay}};
  report["provenance"] = Provenance(options, {{"sensor_noise", args.seed}});

  const std::filesystem::path csv(args.out);
  WriteForceLogCsv(csv, log);
  WriteFileAtomically(ForceReportPath(csv), [&](std::ostream& out) { out << report.dump(2) << "\n"; });
  if (!metrics.HasSteadyState()) {
    // The report is written and exits 0 like any whose metrics fail; this says why they do.
    spdlog::warn("control: {} -> {}", NullMetricsReason(metrics), args.out);
    return;
  }
  spdlog::info("control: force mean {:.3f} N, RMS error {:.3f} N, overshoot {:.3f} N over {} samples -> {}",
               metrics.force_mean_N, metrics.force_rms_error_N, metrics.contact_overshoot_N, metrics.samples,
               args.out);
}

}  // namespace

void RegisterControl(CLI::App& app) {
  auto args = std::make_shared<ControlArgs>();
  CLI::App* sub = app.add_subcommand("control", "Replay a planned trajectory on the simulated contact with a force controller");
  sub->add_option("--traj", args->traj, "Trajectory CSV t,x,y,z,vx,vy,vz,nx,ny,nz,gamma")->required();
  sub->add_option("--surface", args->surface, "True surface mesh (.ply) the tool presses on")->required();
  sub->add_option("--out", args->out, "Force log FORCE.csv (FORCE.json is written beside it)")->required();
  sub->add_option("--controller", args->controller, "iaac | admittance | pos-adaptive | vel-adaptive")
      ->capture_default_str();
  sub->add_option("--period", args->period, "Control and sensor period T [s]")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--desired-force", args->desired_force, "Desired press F_d, compressive [N]")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--hold", args->hold,
                  "Keep pressing at the trajectory's last point for this long [s] (0: end at the last point)")
      ->capture_default_str();
  sub->add_option("--m", args->m, "Virtual mass along the tool axis [kg]")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--b", args->b, "Damping along the tool axis [N s/m]")->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--k", args->k, "Stiffness along the tool axis [N/m]")->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--ki", args->ki, "Integral gain k_i [1/s] (sigma = k_i T for the adaptive baselines)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--ke", args->ke, "Environment stiffness k_e [N/m] (simulated, and assumed by the bound)")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_option("--ke-range", args->ke_range,
                  "MIN,MAX: the stiffness range the controller must hold [N/m] (its damping is scheduled over it and "
                  "checked at start-up; default 1000,50000, widened to include --ke)");
  sub->add_option("--unresolved-slope", args->unresolved_slope, kUnresolvedSlopeHelp)
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--noise", args->noise, "Force sensor noise, standard deviation [N]")->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--bias", args->bias, "Force sensor bias along the tool axis [N]")->check(FiniteNumber())
      ->capture_default_str();
  sub->add_option("--friction", args->friction, "Coulomb friction coefficient")->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--tool-radius", args->tool_radius,
                  "Ball tool radius [m] (default: the plan's tool_radius_m in the JSON beside --traj, written by glide "
                  "plan and glide run; else 0)")
      ->check(NonNegativeNumber());
  sub->add_option("--robot-lag", args->robot_lag, "Robot position-loop time constant [s] (0 = perfect)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--robot-delay", args->robot_delay, "Robot dead time [control periods]")->check(CLI::Range(0, 100))
      ->capture_default_str();
  sub->add_option("--seed", args->seed, "Seed of the sensor noise")->check(SeedNumber())->capture_default_str();
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
