#pragma once
// A self-contained HTML report: a title, notes, a table of metrics with pass/fail, and a
// list of plotly.js plots (each a plain JSON spec, so any stage can add its own). plotly.js
// is inlined (one file a user opens anywhere) or, for a batch, referenced beside it.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace glide::report {

/// One plot: plotly's `data` (array of traces) and `layout`. `is_3d` marks plots drawn with
/// WebGL (scatter3d, mesh3d), which the report's checks expect a canvas for.
struct PlotSpec {
  std::string id;     // unique, [a-z0-9_-]
  std::string title;  // heading above the plot
  nlohmann::json data = nlohmann::json::array();
  nlohmann::json layout = nlohmann::json::object();
  bool is_3d = false;
  std::string caption;  // optional text under the plot
};

/// One row of the metric table. A row without threshold is informational.
struct MetricRow {
  std::string key;          // e.g. "vs_reference.band_rms_m"
  double value = 0.0;       // SI, as in metrics.json (NaN shows as "n/a" and fails a threshold)
  std::string description;
  std::optional<double> threshold;
  bool upper_bound = true;  // pass if value <= threshold (else value >= threshold)
  [[nodiscard]] std::optional<bool> Pass() const;
};

/// The verdict over a metric table: the pass/fail of every thresholded row. The one
/// judgement `glide report` and `glide run` both record (metrics.json, run.json) and show.
struct Verdict {
  nlohmann::json pass = nlohmann::json::object();  // row key -> pass, thresholded rows only
  int thresholded = 0;
  int passed = 0;
  std::vector<MetricRow> failing;  // the failing rows, in table order
  [[nodiscard]] bool AllPass() const { return passed == thresholded; }
  /// "PASS: 21 of 21 thresholded metrics pass" or "FAIL: 2 of 21 thresholded metrics fail
  /// (control.force_rms_error_N 0.96 > 0.5, plan.reached 0 < 1)"; a missing value reads n/a.
  [[nodiscard]] std::string Summary() const;
};

/// Judges every row with a threshold (MetricRow::Pass).
Verdict JudgeMetrics(const std::vector<MetricRow>& rows);

/// "control.force_rms_error_N 0.96 > 0.5": a failing row, its value against its threshold.
std::string DescribeFailure(const MetricRow& row);

struct HtmlReport {
  std::string title;
  std::vector<std::string> notes;  // paragraphs under the title (plain text, escaped)
  std::vector<MetricRow> metrics;  // the table lists the failing rows first, then the rest in order
  std::vector<PlotSpec> plots;
};

/// Where plotly.min.js is: $GLIDE_PLOTLY_JS if set, else node_modules/plotly.js-dist-min/
/// plotly.min.js in the first of the executable's folder, the working folder and glide's
/// source tree (or any of their parents) that has it.
/// @throws Error naming what was tried when it is nowhere (run `npm ci` at the project root).
std::filesystem::path FindPlotlyJs();

struct HtmlOptions {
  /// Unset: inline the file FindPlotlyJs() finds. Set: `<script src="...">` (a batch writes
  /// one copy beside its reports and points them at it).
  std::optional<std::string> plotly_src;
};

/// Renders the page. JavaScript errors (window.onerror) are copied into the element
/// #js-errors, and #render-status reads "rendered N of M" once plotly has drawn the plots.
std::string RenderHtml(const HtmlReport& report, const HtmlOptions& options = {});

/// Writes RenderHtml(...) to `path` atomically.
void WriteHtmlReport(const std::filesystem::path& path, const HtmlReport& report, const HtmlOptions& options = {});

/// Escapes text for HTML element content and attributes.
std::string EscapeHtml(const std::string& text);

}  // namespace glide::report
