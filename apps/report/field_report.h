#pragma once
// The surface-fit quality report: a learned field checked against an independent reference
// (a CGAL reconstruction of the same points, else the truth mesh) and against truth.ply when
// given, on the part of each that the capture saw (the rest of the truth informational). Writes DIR/metrics.json and DIR/report.html (and
// DIR/reconstruction.ply when one was made). docs/metrics.md documents every key and threshold.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "apps/report/html_report.h"
#include "io/geometry.h"
#include "surface/distance_field.h"
#include "surface/field_metrics.h"
#include "surface/reconstruction.h"

namespace glide::report {

/// Pass/fail thresholds (docs/metrics.md explains each choice).
struct Thresholds {
  double validation_rms_m = 0.001;          // field.validation_rms_m <=
  double gamma_at_vertices_p95_m = 0.002;   // vs_*.gamma_at_vertices_p95_m <=
  double band_rms_m = 0.001;                // vs_*.band_rms_m <=
  double normal_p95_deg = 10.0;             // vs_*.normal_p95_deg <=
  double hausdorff_m = 0.005;               // vs_*.hausdorff_m <=
  double coverage_1mm = 0.90;               // vs_*.coverage_1mm >=
};

struct FieldReportInputs {
  nlohmann::json field_metadata = nlohmann::json::object();  // the model's metadata (FieldModel::metadata)
  SurfaceCloud cloud;                                        // the points the field was fitted to (base frame)
  std::optional<TriangleMesh> truth;                         // e.g. a synthetic capture's truth.ply
  std::string model_name = "model", cloud_name = "cloud", truth_name = "truth";
  nlohmann::json options = nlohmann::json::object();  // recorded in the provenance
  nlohmann::json seeds = nlohmann::json::object();
  FieldMetricsOptions metrics;
  ReconstructionOptions reconstruction;
  int min_points_to_reconstruct = 200;  // sparser clouds (taught contacts) are not reconstructed
  double box_margin_m = 0.01;           // [m] the metrics box is the cloud's bounding box grown by this
  Thresholds thresholds;
  std::vector<PlotSpec> extra_plots;  // appended after the report's own plots
  HtmlOptions html;
};

struct FieldReportResult {
  nlohmann::json metrics;                     // what metrics.json holds
  bool validated = false;                     // a reference existed
  bool all_pass = false;                      // every thresholded metric passed (and validated)
  std::optional<Reconstruction> reconstruction;
};

/// Computes everything and writes DIR/metrics.json and DIR/report.html (DIR is created).
/// @throws InputError on an empty cloud, a cloud outside the field's frame, a bad truth mesh;
/// Error when plotly.js cannot be found or a file cannot be written.
FieldReportResult WriteFieldReport(const std::filesystem::path& dir, const DistanceField& field,
                                   const FieldReportInputs& inputs);

/// The field's own error on held-out points. The raw held-out RMS compares Gamma at probes
/// p + t n of held-out points p with t, so it holds the points' noise along n as well as the
/// field's error; with the two independent, the field's part is
/// validation_rms = sqrt(max(0, raw^2 - noise^2)), noise the fit's estimate of it.
struct FieldError {
  double validation_rms_m = 0.0;   // [m] the field's error (thresholded)
  double heldout_rms_raw_m = 0.0;  // [m] the raw held-out RMS (model file: fit.validation.rms_m)
  double noise_estimate_m = 0.0;   // [m] model file: fit.noise_estimate_m
};

/// From the raw held-out RMS and the noise estimate [m] (a NaN noise counts as 0).
FieldError FieldErrorOf(double heldout_rms_raw_m, double noise_estimate_m);
/// From a model's metadata; NaN for what it lacks.
FieldError FieldErrorFromMetadata(const nlohmann::json& metadata);
/// Keys validation_rms_m, heldout_rms_raw_m, noise_estimate_m.
nlohmann::json FieldErrorJson(const FieldError& error);
/// The metric-table rows of the field's error, keys prefixed by `prefix` ("field.").
void AddFieldErrorRows(std::vector<MetricRow>& rows, const std::string& prefix, const FieldError& error,
                       const Thresholds& thresholds);

/// The `vs_reference` / `vs_truth` object of metrics.json for one comparison.
nlohmann::json ComparisonJson(const FieldMetrics& metrics);

/// The metric-table rows of one comparison, keys prefixed by `prefix` ("vs_reference").
void AddComparisonRows(std::vector<MetricRow>& rows, const std::string& prefix, const FieldMetrics& metrics,
                       const Thresholds& thresholds);

/// The report's own plots, for reuse: 3D view, Gamma slice, histograms.
std::vector<PlotSpec> FieldPlots(const DistanceField& field, const SurfaceCloud& cloud,
                                 const TriangleMesh* reconstruction, const TriangleMesh* truth,
                                 const FieldMetrics* vs_reference, const FieldMetrics* vs_truth,
                                 const Eigen::AlignedBox3d& box);

}  // namespace glide::report
