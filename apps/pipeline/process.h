#pragma once
// `glide process DATASET --out DIR`: perceive, fit and report every item of a dataset
// folder (apps/pipeline/batch.h finds the items and runs them in parallel).

#include <filesystem>

#include <nlohmann/json.hpp>

#include "apps/pipeline/batch.h"
#include "apps/report/field_report.h"
#include "perception/perception.h"
#include "surface/svr_fit.h"

namespace glide {

struct ProcessOptions {
  PerceptionOptions perception;  // contacts items use its tool_radius and force threshold
  FitOptions fit;
  BatchOptions batch;
};

/// One item into `item_out`: cloud.ply (the perceived points), field.model, metrics.json
/// and report.html (the capture's truth.ply, when it has one, as the second reference).
/// Returns the item's metrics (metrics.json's content). `html` says where plotly.js is.
/// @throws what the stages throw (InputError for bad input).
nlohmann::json ProcessItem(const BatchItem& item, const std::filesystem::path& item_out, const ProcessOptions& options,
                           const report::HtmlOptions& html);

/// Every item of `dataset` into `out/<name>/`, with one plotly.min.js in `out` that the
/// reports point at, and out/summary.csv + out/summary.json.
BatchResult ProcessDataset(const std::filesystem::path& dataset, const std::filesystem::path& out,
                           const ProcessOptions& options);

}  // namespace glide
