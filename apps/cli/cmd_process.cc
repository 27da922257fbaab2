// glide process DATASET --out DIR: offline processing of a dataset folder (apps/pipeline/process.h).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>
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
    std::string shard;
    int shard_count = 0;
    std::vector<std::string> merge;
    ProcessOptions options;
  };
  auto args = std::make_shared<Args>();
  args->options.fit.time_budget_s = 5.0;
  CLI::App* sub = app.add_subcommand(
      "process",
      "Offline processing of a dataset folder: perceive, fit and report every capture subfolder (with a "
      "depth.png) and every top-level contacts CSV; or, with --merge, combine the summaries of its shards");
  AddCommonOptions(sub);
  sub->add_option("dataset", args->dataset, "Dataset folder (not with --merge)");  // checked after the options
  sub->add_option("--out", args->out, "Output folder: one subfolder per item, summary.csv, summary.json")->required();
  sub->add_option("--shard", args->shard,
                  "Process only shard I of N (I/N, I from 0): the sorted item names dealt round robin; default: from "
                  "SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX when set, else the whole dataset");
  sub->add_option("--shard-count", args->shard_count,
                  "Number of shards when the index comes from the environment (required with JOB_COMPLETION_INDEX; "
                  "overrides SLURM_ARRAY_TASK_COUNT)")
      ->check(CLI::PositiveNumber);
  sub->add_option(
         "--merge", args->merge,
         "Combine the summaries of every shard (their --out folders) into --out's summary.csv and summary.json")
      ->expected(1, -1);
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
    if (!args->merge.empty()) {
      if (!args->dataset.empty()) throw InputError("--merge: give the shards' output folders, not a dataset");
      if (!args->shard.empty() || args->shard_count > 0)
        throw InputError("--merge: --shard and --shard-count do not apply");
      std::vector<std::filesystem::path> shards(args->merge.begin(), args->merge.end());
      const BatchResult result = MergeBatchSummaries(shards, args->out);
      std::printf("glide process: merged %zu shards: %zu items, %d failed, %d skipped; summary in %s/summary.json\n",
                  shards.size(), result.items.size(), result.failed, result.skipped, args->out.c_str());
      if (result.failed > 0) throw ExitCode{1};
      return;
    }
    if (args->dataset.empty()) throw InputError("dataset: a dataset folder is required (or --merge DIR...)");
    ProcessOptions options = args->options;
    options.fit.preset = ParseFieldPreset(args->preset);
    options.fit.split_pieces = !args->one_piece;
    if (!args->shard.empty()) {
      if (args->shard_count > 0) throw InputError("--shard-count: not with --shard (I/N gives the count)");
      options.batch.shard = ParseShard(args->shard);
    } else if (const auto shard = ShardFromEnvironment(
                   [](const std::string& name) -> std::optional<std::string> {
                     const char* value = std::getenv(name.c_str());
                     if (value == nullptr || *value == '\0') return std::nullopt;
                     return std::string(value);
                   },
                   args->shard_count)) {
      options.batch.shard = *shard;
    } else if (args->shard_count > 0) {
      throw InputError("--shard-count: neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set (give --shard I/N)");
    }
    // Every option before the dataset is read.
    ValidateFitOptions(options.fit);
    NamingOptions({{"tool_radius", "--tool-radius"}, {"contact_force_threshold", "--contact-threshold"}},
                  [&] { options.perception.Validate(); });
    if (!std::filesystem::is_directory(args->dataset)) {
      throw InputError(fmt::format("{}: no such dataset folder", args->dataset));
    }
    // What the figures depend on (the number of parallel items does not change them):
    // recorded in every item's metrics and in the summary, compared by --merge.
    options.batch.options = {{"preset", args->preset},
                             {"time_budget_s", options.fit.time_budget_s},
                             {"split_pieces", options.fit.split_pieces},
                             {"tool_radius_m", options.perception.tool_radius},
                             {"contact_threshold_N", options.perception.contact_force_threshold}};
    options.batch.progress = spdlog::get_level() <= spdlog::level::info;
    if (options.batch.shard.sharded()) {
      spdlog::info("shard {}/{} (from {})", options.batch.shard.index, options.batch.shard.count,
                   options.batch.shard.source);
    }
    const BatchResult result = ProcessDataset(args->dataset, args->out, options);
    if (result.shard.sharded()) {
      std::printf("glide process: shard %d/%d: %zu of %zu items, %d failed, %d skipped; summary in %s/summary.json\n",
                  result.shard.index, result.shard.count, result.items.size(), result.dataset_items, result.failed,
                  result.skipped, args->out.c_str());
    } else {
      std::printf("glide process: %zu items, %d failed, %d skipped; summary in %s/summary.json\n", result.items.size(),
                  result.failed, result.skipped, args->out.c_str());
    }
    if (result.failed > 0) throw ExitCode{1};
  });
}

}  // namespace glide::cli
