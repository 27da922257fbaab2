// `glide report --model MODEL --cloud CLOUD [--truth MESH] --out DIR`: the surface-fit
// quality report (DIR/metrics.json, DIR/report.html; docs/metrics.md). Thin: the report
// itself is apps/report's WriteFieldReport.

#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "apps/cli/cli_common.h"
#include "apps/report/field_report.h"
#include "io/error.h"
#include "io/formats.h"
#include "surface/field_model.h"

namespace glide::cli {
namespace {

struct ReportArgs {
  std::string model, cloud, truth, out;
  bool strict = false;
  double band_m = 0.005;
  int samples = 20000;
  std::uint64_t seed = 1;
};

void Run(const ReportArgs& args) {
  for (const auto* file : {&args.model, &args.cloud}) {
    if (!std::filesystem::is_regular_file(*file)) throw InputError(fmt::format("{}: no such file", *file));
  }
  report::FieldReportInputs in;
  const FieldModel model = ReadFieldModel(args.model);
  in.field_metadata = model.metadata;
  in.cloud = ReadCloud(args.cloud);
  if (!args.truth.empty()) in.truth = ReadMeshPly(args.truth);
  in.model_name = args.model;
  in.cloud_name = args.cloud;
  in.truth_name = args.truth.empty() ? "truth" : args.truth;
  in.metrics.band_m = args.band_m;
  in.metrics.surface_samples = args.samples;
  in.metrics.seed = args.seed;
  in.options = {{"model", args.model}, {"cloud", args.cloud}, {"truth", args.truth}, {"out", args.out},
                {"band_m", args.band_m}, {"samples", args.samples}, {"strict", args.strict}};
  in.seeds = {{"sampling", args.seed}};
  const auto result = report::WriteFieldReport(args.out, model.field, in);
  spdlog::info("report: reference {}, {} -> {}/metrics.json, {}/report.html",
               result.metrics["reference"]["kind"].get<std::string>(), result.all_pass ? "pass" : "FAIL", args.out,
               args.out);
  if (args.strict && !result.all_pass) {
    std::fprintf(stderr, "glide: error: %s\n",
                 result.validated ? "report: some metrics fail their thresholds (--strict)"
                                  : "report: no reference surface, the field is not validated (--strict)");
    throw ExitCode{1};
  }
}

}  // namespace

void RegisterReport(CLI::App& app) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* sub = app.add_subcommand("report", "Surface-fit quality report: a field against a reconstruction and truth");
  sub->add_option("--model", args->model, "Distance-field model (glide fit output)")->required();
  sub->add_option("--cloud", args->cloud, "Surface points the field was fitted to (.pcd/.ply/.csv)")->required();
  sub->add_option("--truth", args->truth, "Truth mesh (.ply), e.g. a synthetic capture's truth.ply");
  sub->add_option("--out", args->out, "Output folder (created)")->required();
  sub->add_option("--band", args->band_m, "Band half-width for Gamma vs signed distance [m]")
      ->check(PositiveNumber());
  sub->add_option("--samples", args->samples, "Samples on each mesh")->check(CLI::Range(100, 10000000));
  sub->add_option("--sampling-seed", args->seed, "Seed of the mesh sampling")->check(SeedNumber());
  sub->add_flag("--strict", args->strict, "Exit 1 when a metric fails its threshold or there is no reference");
  AddCommonOptions(sub);
  sub->callback([args] { Run(*args); });
}

}  // namespace glide::cli
