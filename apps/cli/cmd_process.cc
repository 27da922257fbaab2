// glide process DATASET --out DIR: offline processing of a dataset folder (apps/pipeline/process.h).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "apps/cli/cli_common.h"
#include "apps/pipeline/process.h"
#include "io/error.h"
#include "perception/perception.h"
#include "surface/svr_fit.h"

namespace glide::cli {

void RegisterProcess(CLI::App& app) {
  struct Args {
    std::string dataset;
    std::string out;
    std::string preset = "auto";
    bool one_piece = false;
    ProcessOptions options;
  };
  auto args = std::make_shared<Args>();
  args->options.fit.time_budget_s = 5.0;
  CLI::App* sub = app.add_subcommand(
      "process", "Offline processing of a dataset folder: perceive, fit and report every capture subfolder (with a "
                 "depth.png) and every top-level contacts CSV");
  AddCommonOptions(sub);
  sub->add_option("dataset", args->dataset, "Dataset folder")->required();  // checked after the options
  sub->add_option("--out", args->out, "Output folder: one subfolder per item, summary.csv, summary.json")->required();
  sub->add_option("--jobs,-j", args->options.batch.jobs, "Items processed in parallel (0: one per core)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_flag("--overwrite", args->options.batch.overwrite, "Redo items that finished in an earlier run");
  sub->add_option("--preset", args->preset, "Field preset: auto | paper")
      ->check(CLI::IsMember({"auto", "paper"}))
      ->capture_default_str();
  sub->add_option("--time-budget", args->options.fit.time_budget_s, "Fit time budget per item [s]")
      ->check(PositiveNumber())
      ->capture_default_str();
  sub->add_flag("--one-piece", args->one_piece, "Fit one field per item (no face / wall-side split)");
  sub->add_option("--tool-radius", args->options.perception.tool_radius,
                  "Tool radius of the taught contacts [m] (contacts items)")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->add_option("--contact-threshold", args->options.perception.contact_force_threshold,
                  "Contact force threshold of taught contacts [N]")
      ->check(NonNegativeNumber())
      ->capture_default_str();
  sub->callback([args] {
    ProcessOptions options = args->options;
    options.fit.preset = ParseFieldPreset(args->preset);
    options.fit.split_pieces = !args->one_piece;
    // Every option before the dataset is read.
    ValidateFitOptions(options.fit);
    NamingOptions({{"tool_radius", "--tool-radius"}, {"contact_force_threshold", "--contact-threshold"}},
                  [&] { ValidatePerceptionOptions(options.perception); });
    if (!std::filesystem::is_directory(args->dataset)) {
      throw InputError(fmt::format("{}: no such dataset folder", args->dataset));
    }
    options.batch.options = {{"preset", args->preset},
                             {"time_budget_s", options.fit.time_budget_s},
                             {"split_pieces", options.fit.split_pieces},
                             {"tool_radius_m", options.perception.tool_radius},
                             {"jobs", options.batch.jobs}};
    const BatchResult result = ProcessDataset(args->dataset, args->out, options);
    std::printf("glide process: %zu items, %d failed, %d skipped; summary in %s/summary.json\n", result.items.size(),
                result.failed, result.skipped, args->out.c_str());
    if (result.failed > 0) throw ExitCode{1};
  });
}

}  // namespace glide::cli
