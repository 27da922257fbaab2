#include "apps/report/field_report.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/error.h"
#include "io/formats.h"
#include "io/version.h"
#include "surface/mesh_scene.h"

namespace glide::report {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Rounds to 10 micrometres (plots only; keeps the page small).
double Short(double v) { return std::round(v * 1e5) / 1e5; }

nlohmann::json MeshTrace(const TriangleMesh& mesh, const std::string& name, const std::string& colour, double opacity) {
  std::vector<double> x, y, z;
  for (Eigen::Index v = 0; v < mesh.vertices.cols(); ++v) {
    x.push_back(Short(mesh.vertices(0, v)));
    y.push_back(Short(mesh.vertices(1, v)));
    z.push_back(Short(mesh.vertices(2, v)));
  }
  std::vector<int> i, j, k;
  for (Eigen::Index f = 0; f < mesh.triangles.cols(); ++f) {
    i.push_back(mesh.triangles(0, f));
    j.push_back(mesh.triangles(1, f));
    k.push_back(mesh.triangles(2, f));
  }
  return {{"type", "mesh3d"}, {"name", name}, {"x", x}, {"y", y}, {"z", z}, {"i", i}, {"j", j}, {"k", k},
          {"color", colour}, {"opacity", opacity}, {"showlegend", true}, {"flatshading", false}};
}

nlohmann::json Histogram(const std::vector<double>& values, double scale, const std::string& name) {
  std::vector<double> scaled;
  scaled.reserve(values.size());
  for (double v : values) {
    if (std::isfinite(v)) scaled.push_back(std::round(v * scale * 1e4) / 1e4);
  }
  return {{"type", "histogram"}, {"name", name}, {"x", scaled}, {"opacity", 0.6}, {"nbinsx", 60}};
}

double MetaNumber(const nlohmann::json& meta, std::initializer_list<const char*> path) {
  const nlohmann::json* node = &meta;
  for (const char* key : path) {
    if (!node->is_object() || !node->contains(key)) return kNaN;
    node = &node->at(key);
  }
  return node->is_number() ? node->get<double>() : kNaN;
}

}  // namespace

nlohmann::json ComparisonJson(const FieldMetrics& m) {
  return {{"gamma_at_vertices_p95_m", m.gamma_at_vertices.p95_abs},
          {"gamma_at_vertices_mean_m", m.gamma_at_vertices.mean},
          {"gamma_at_vertices_count", m.gamma_at_vertices.count},
          {"band_mean_m", m.band.mean},
          {"band_rms_m", m.band.rms},
          {"band_p95_m", m.band.p95_abs},
          {"band_max_m", m.band.max_abs},
          {"band_count", m.band.count},
          {"normal_p95_deg", m.normal_deg.p95_abs},
          {"normal_mean_deg", m.normal_deg.mean},
          {"hausdorff_m", m.hausdorff_m},
          {"mean_distance_m", m.mean_distance_m},
          {"zero_to_reference_max_m", m.zero_to_reference.max_abs},
          {"reference_to_zero_max_m", m.reference_to_zero.max_abs},
          {"coverage_1mm", m.coverage},
          {"zero_set_triangles", m.zero_set.triangles.cols()},
          {"zero_set_area_m2", m.zero_set_area_m2},
          {"untrusted_zero_set_area_m2", m.untrusted_zero_set_area_m2},
          {"grid_step_m", m.grid_step_m},
          {"part", m.part == MeasuredPart::kSeen ? "seen" : "unseen"},
          {"observed", m.observed},
          {"samples_in_box", m.samples_in_box},
          {"measured_samples", m.measured_samples},
          {"normal_count", m.smooth_samples}};
}

FieldError FieldErrorOf(double heldout_rms_raw_m, double noise_estimate_m) {
  FieldError e;
  e.heldout_rms_raw_m = heldout_rms_raw_m;
  e.noise_estimate_m = noise_estimate_m;
  const double noise = std::isfinite(noise_estimate_m) ? noise_estimate_m : 0.0;
  e.validation_rms_m = std::isfinite(heldout_rms_raw_m)
                           ? std::sqrt(std::max(0.0, heldout_rms_raw_m * heldout_rms_raw_m - noise * noise))
                           : kNaN;
  return e;
}

FieldError FieldErrorFromMetadata(const nlohmann::json& metadata) {
  return FieldErrorOf(MetaNumber(metadata, {"fit", "validation", "rms_m"}),
                      MetaNumber(metadata, {"fit", "noise_estimate_m"}));
}

nlohmann::json FieldErrorJson(const FieldError& e) {
  // null, not NaN, for what the model lacks: the document reads back equal to what was written.
  const auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"validation_rms_m", number(e.validation_rms_m)},
          {"heldout_rms_raw_m", number(e.heldout_rms_raw_m)},
          {"noise_estimate_m", number(e.noise_estimate_m)}};
}

void AddFieldErrorRows(std::vector<MetricRow>& rows, const std::string& prefix, const FieldError& e,
                       const Thresholds& t) {
  rows.push_back({prefix + "validation_rms_m", e.validation_rms_m,
                  "the field's own error on held-out points: sqrt(raw^2 - noise^2)", t.validation_rms_m, true});
  rows.push_back({prefix + "heldout_rms_raw_m", e.heldout_rms_raw_m,
                  "RMS of Gamma on held-out probes against their offsets (the points' noise included)", std::nullopt,
                  true});
  rows.push_back({prefix + "noise_estimate_m", e.noise_estimate_m, "the points' noise (local plane-fit residual)",
                  std::nullopt, true});
}

void AddComparisonRows(std::vector<MetricRow>& rows, const std::string& prefix, const FieldMetrics& m, const Thresholds& t) {
  if (m.part == MeasuredPart::kUnseen) {
    // Informational: how the field extrapolates where the capture saw nothing; no threshold.
    rows.push_back({prefix + ".band_rms_m", m.band.rms, "RMS of Gamma - signed distance within the band (unseen part)",
                    std::nullopt, true});
    rows.push_back({prefix + ".band_mean_m", m.band.mean, "signed mean of Gamma - signed distance (unseen part)",
                    std::nullopt, true});
    rows.push_back({prefix + ".normal_p95_deg", m.normal_deg.p95_abs,
                    "95th percentile of the normal angle (unseen part, where the reference is smooth)", std::nullopt,
                    true});
    rows.push_back({prefix + ".measured_samples", static_cast<double>(m.measured_samples),
                    "reference samples in the unseen part", std::nullopt, true});
    return;
  }
  rows.push_back({prefix + ".gamma_at_vertices_p95_m", m.gamma_at_vertices.p95_abs,
                  "95th percentile of |Gamma| at the reference's vertices", t.gamma_at_vertices_p95_m, true});
  rows.push_back({prefix + ".band_mean_m", m.band.mean, "signed mean of Gamma - signed distance within the band",
                  std::nullopt, true});
  rows.push_back({prefix + ".band_rms_m", m.band.rms, "RMS of Gamma - signed distance within the band", t.band_rms_m,
                  true});
  rows.push_back({prefix + ".band_p95_m", m.band.p95_abs, "95th percentile of |Gamma - signed distance|", std::nullopt,
                  true});
  rows.push_back({prefix + ".band_max_m", m.band.max_abs, "largest |Gamma - signed distance|", std::nullopt, true});
  rows.push_back({prefix + ".normal_p95_deg", m.normal_deg.p95_abs,
                  "95th percentile of the angle between grad Gamma and the reference's normal", t.normal_p95_deg, true});
  rows.push_back({prefix + ".hausdorff_m", m.hausdorff_m, "symmetric Hausdorff distance, zero set vs reference",
                  t.hausdorff_m, true});
  rows.push_back({prefix + ".mean_distance_m", m.mean_distance_m, "symmetric mean distance, zero set vs reference",
                  std::nullopt, true});
  rows.push_back({prefix + ".coverage_1mm", m.coverage, "fraction of the reference within 1 mm of the zero set",
                  t.coverage_1mm, false});
  rows.push_back({prefix + ".measured_samples", static_cast<double>(m.measured_samples),
                  "reference samples in the part the capture saw", std::nullopt, true});
  rows.push_back({prefix + ".untrusted_zero_set_area_m2", m.untrusted_zero_set_area_m2,
                  "area of the zero set off the seen surface (clipped away, not judged) [m^2]", std::nullopt, true});
}

std::vector<PlotSpec> FieldPlots(const DistanceField& field, const SurfaceCloud& cloud,
                                 const TriangleMesh* reconstruction, const TriangleMesh* truth,
                                 const FieldMetrics* vs_reference, const FieldMetrics* vs_truth,
                                 const Eigen::AlignedBox3d& box) {
  std::vector<PlotSpec> plots;
  // 1. 3D view.
  {
    PlotSpec p;
    p.id = "view3d";
    p.title = "3D view: points, reconstruction, zero set coloured by its distance to the reference";
    p.is_3d = true;
    std::vector<double> x, y, z;
    Eigen::Index finite = 0;
    for (Eigen::Index i = 0; i < cloud.size(); ++i) finite += cloud.points.col(i).allFinite() ? 1 : 0;
    const Eigen::Index stride = std::max<Eigen::Index>(1, finite / 15000);
    Eigen::Index seen = 0;
    for (Eigen::Index i = 0; i < cloud.size(); ++i) {
      if (!cloud.points.col(i).allFinite()) continue;
      if (seen++ % stride != 0) continue;
      x.push_back(Short(cloud.points(0, i)));
      y.push_back(Short(cloud.points(1, i)));
      z.push_back(Short(cloud.points(2, i)));
    }
    p.data.push_back({{"type", "scatter3d"}, {"mode", "markers"}, {"name", "points"}, {"x", x}, {"y", y}, {"z", z},
                      {"marker", {{"size", 1.5}, {"color", "#333333"}}}});
    if (reconstruction != nullptr) p.data.push_back(MeshTrace(*reconstruction, "reconstruction", "#b0b0b0", 0.5));
    if (truth != nullptr) {
      nlohmann::json t = MeshTrace(*truth, "truth", "#7fb2e5", 0.35);
      t["visible"] = "legendonly";
      p.data.push_back(t);
    }
    const FieldMetrics* coloured = vs_reference != nullptr ? vs_reference : vs_truth;
    if (coloured != nullptr && coloured->zero_set.triangles.cols() > 0) {
      nlohmann::json zs = MeshTrace(coloured->zero_set, "zero set of Gamma", "#e07b39", 0.9);
      std::vector<double> error_mm;
      double span = 0.0;
      for (Eigen::Index v = 0; v < coloured->zero_set_vertex_error.size(); ++v) {
        const double e = coloured->zero_set_vertex_error(v);
        error_mm.push_back(std::isfinite(e) ? std::round(e * 1e6) / 1e3 : 0.0);
        if (std::isfinite(e)) span = std::max(span, std::abs(e) * 1e3);
      }
      span = std::clamp(span, 0.1, 5.0);
      zs.erase("color");
      zs["intensity"] = error_mm;
      zs["colorscale"] = "RdBu";
      zs["reversescale"] = true;
      zs["cmin"] = -span;
      zs["cmax"] = span;
      zs["colorbar"] = {{"title", {{"text", "zero set to reference [mm]"}}}};
      p.data.push_back(zs);
    } else {
      const TriangleMesh zero = ExtractZeroSet(field, box, std::max(0.0005, box.sizes().maxCoeff() / 120.0));
      if (zero.triangles.cols() > 0) p.data.push_back(MeshTrace(zero, "zero set of Gamma", "#e07b39", 0.9));
    }
    p.layout = {{"scene", {{"aspectmode", "data"},
                           {"xaxis", {{"title", {{"text", "x [m]"}}}}},
                           {"yaxis", {{"title", {{"text", "y [m]"}}}}},
                           {"zaxis", {{"title", {{"text", "z [m]"}}}}}}},
                {"margin", {{"l", 0}, {"r", 0}, {"t", 30}, {"b", 0}}},
                {"legend", {{"x", 0}, {"y", 1}}}};
    plots.push_back(std::move(p));
  }
  // 2. Gamma on a vertical slice through the box centre (x-z plane), with contour lines.
  {
    PlotSpec p;
    p.id = "slice";
    p.title = "Gamma on the slice y = box centre (heat map with contour lines, mm)";
    const Eigen::Vector3d c = box.center();
    const double half_z = std::max(0.5 * box.sizes().z(), 0.03);
    const int nx = 160, nz = 90;
    std::vector<double> xs, zs;
    for (int i = 0; i < nx; ++i) xs.push_back(Short(box.min().x() + box.sizes().x() * i / (nx - 1)));
    for (int k = 0; k < nz; ++k) zs.push_back(Short(c.z() - half_z + 2 * half_z * k / (nz - 1)));
    nlohmann::json grid = nlohmann::json::array();
    for (int k = 0; k < nz; ++k) {
      std::vector<double> row;
      for (int i = 0; i < nx; ++i) row.push_back(std::round(field.Gamma({xs[i], c.y(), zs[k]}) * 1e5) / 1e2);
      grid.push_back(row);
    }
    p.data.push_back({{"type", "contour"}, {"x", xs}, {"y", zs}, {"z", grid}, {"colorscale", "RdBu"},
                      {"reversescale", true}, {"zmid", 0.0},
                      {"contours", {{"coloring", "heatmap"}, {"showlabels", true}, {"start", -30}, {"end", 30},
                                    {"size", 2}}},
                      {"colorbar", {{"title", {{"text", "Gamma [mm]"}}}}},
                      {"name", "Gamma"}});
    p.layout = {{"xaxis", {{"title", {{"text", "x [m]"}}}}},
                {"yaxis", {{"title", {{"text", "z [m]"}}}, {"scaleanchor", "x"}}},
                {"margin", {{"t", 30}}}};
    p.caption = "Contours every 2 mm; the zero contour is the learned surface.";
    plots.push_back(std::move(p));
  }
  // 3. Histograms.
  if (vs_reference != nullptr || vs_truth != nullptr) {
    struct Kind {
      const char* id;
      const char* title;
      const char* axis;
      double scale;
      const std::vector<double> FieldMetrics::*values;
    };
    const Kind kinds[] = {
        {"hist_band", "Gamma - signed distance within the band", "error [mm]", 1e3, &FieldMetrics::band_error},
        {"hist_vertices", "Gamma at the reference's vertices", "Gamma [mm]", 1e3, &FieldMetrics::vertex_gamma},
        {"hist_normals", "Angle between grad Gamma and the reference's normals", "angle [deg]", 1.0,
         &FieldMetrics::normal_angle_deg},
    };
    for (const auto& kind : kinds) {
      PlotSpec p;
      p.id = kind.id;
      p.title = kind.title;
      if (vs_reference != nullptr) p.data.push_back(Histogram(vs_reference->*kind.values, kind.scale, "vs reference"));
      if (vs_truth != nullptr) p.data.push_back(Histogram(vs_truth->*kind.values, kind.scale, "vs truth"));
      p.layout = {{"barmode", "overlay"},
                  {"xaxis", {{"title", {{"text", kind.axis}}}}},
                  {"yaxis", {{"title", {{"text", "count"}}}}},
                  {"margin", {{"t", 30}}}};
      plots.push_back(std::move(p));
    }
  }
  return plots;
}

FieldReportResult WriteFieldReport(const std::filesystem::path& dir, const DistanceField& field,
                                   const FieldReportInputs& in) {
  const Eigen::AlignedBox3d box =
      MetricsBox(in.cloud, field, in.box_margin_m, in.cloud_name.c_str(), in.model_name.c_str());
  if (!in.html.plotly_src) FindPlotlyJs();  // fail early, before the expensive part
  FieldReportResult result;
  std::vector<std::string> notes;

  // The reference: a reconstruction of the same points when they are dense enough.
  Eigen::Index finite = 0;
  for (Eigen::Index i = 0; i < in.cloud.size(); ++i) finite += in.cloud.points.col(i).allFinite() ? 1 : 0;
  std::string kind = "none";
  if (finite >= in.min_points_to_reconstruct && in.cloud.has_normals()) {
    try {
      result.reconstruction = ReconstructSurface(in.cloud, in.reconstruction, in.cloud_name.c_str());
      kind = "reconstruction";
    } catch (const InputError& e) {
      notes.push_back(fmt::format("The points could not be reconstructed ({}).", e.what()));
    }
  } else {
    notes.push_back(fmt::format("{} has {} points{}: too sparse to reconstruct.", in.cloud_name, finite,
                                in.cloud.has_normals() ? "" : " without normals"));
  }
  std::optional<MeshScene> truth_scene;
  if (in.truth) truth_scene.emplace(*in.truth, in.truth_name);
  if (kind == "none" && truth_scene) kind = "truth";

  std::optional<FieldMetrics> vs_reference, vs_truth;
  if (kind == "reconstruction") {
    const MeshScene scene(result.reconstruction->mesh, "reconstruction of " + in.cloud_name);
    vs_reference = ComputeFieldMetrics(field, scene, box, in.metrics, "reconstruction");
  }
  std::optional<FieldMetrics> vs_truth_unseen;
  if (truth_scene) {
    vs_truth = ComputeFieldMetrics(field, *truth_scene, box, in.metrics, in.truth_name.c_str());
    if (field.observed_space() != nullptr) {
      FieldMetricsOptions unseen = in.metrics;
      unseen.part = MeasuredPart::kUnseen;
      vs_truth_unseen = ComputeFieldMetrics(field, *truth_scene, box, unseen, in.truth_name.c_str());
    }
  }
  if (kind == "truth") vs_reference = vs_truth;
  if (field.observed_space() == nullptr) {
    notes.push_back("The model records no observed space (written by an older glide): every metric is measured over "
                    "the whole box, seen or not.");
  }
  result.validated = vs_reference.has_value();
  if (kind == "none") notes.push_back("This report has no reference surface: the field is not validated.");
  if (kind == "truth") notes.push_back(fmt::format("Reference: the truth mesh {}.", in.truth_name));

  // metrics.json
  nlohmann::json metrics;
  const FieldError field_error = FieldErrorFromMetadata(in.field_metadata);
  metrics["field"] = {{"support_vectors", field.size()},
                      {"fit_s", MetaNumber(in.field_metadata, {"fit", "fit_time_s"})},
                      {"sigma_m", field.sigma()},
                      {"source", in.model_name}};
  metrics["field"].update(FieldErrorJson(field_error));
  nlohmann::json reference = {{"kind", kind}, {"source", kind == "truth" ? in.truth_name : in.cloud_name}};
  reference["triangles"] = kind == "reconstruction" ? result.reconstruction->mesh.triangles.cols()
                           : kind == "truth"        ? in.truth->triangles.cols()
                                                    : 0;
  if (result.reconstruction) {
    const auto& r = *result.reconstruction;
    reference["reconstruction"] = {{"average_spacing_m", r.average_spacing_m},
                                   {"noise_estimate_m", r.noise_estimate_m},
                                   {"smoothing_neighbors", r.smoothing_neighbors},
                                   {"points_used", r.points_used},
                                   {"vertices", r.mesh.vertices.cols()},
                                   {"folded_faces_removed", r.folded_faces_removed}};
  }
  metrics["reference"] = reference;
  metrics["vs_reference"] = vs_reference ? ComparisonJson(*vs_reference) : nlohmann::json(nullptr);
  if (vs_truth) metrics["vs_truth"] = ComparisonJson(*vs_truth);
  if (vs_truth_unseen) metrics["vs_truth_unseen"] = ComparisonJson(*vs_truth_unseen);
  metrics["box_m"] = {{"min", {box.min().x(), box.min().y(), box.min().z()}},
                      {"max", {box.max().x(), box.max().y(), box.max().z()}}};
  const Thresholds& t = in.thresholds;
  metrics["thresholds"] = {{"field.validation_rms_m", t.validation_rms_m},
                           {"gamma_at_vertices_p95_m", t.gamma_at_vertices_p95_m},
                           {"band_rms_m", t.band_rms_m},
                           {"normal_p95_deg", t.normal_p95_deg},
                           {"hausdorff_m", t.hausdorff_m},
                           {"coverage_1mm", t.coverage_1mm}};

  std::vector<MetricRow> rows;
  rows.push_back({"field.support_vectors", static_cast<double>(field.size()), "support vectors of the field",
                  std::nullopt, true});
  rows.push_back({"field.fit_s", metrics["field"]["fit_s"].is_number() ? metrics["field"]["fit_s"].get<double>() : kNaN,
                  "time of the final SVR fit [s]", std::nullopt, true});
  AddFieldErrorRows(rows, "field.", field_error, t);
  rows.push_back({"reference.triangles", static_cast<double>(reference["triangles"].get<long long>()),
                  "triangles of the reference (" + kind + ")", std::nullopt, true});
  if (vs_reference) AddComparisonRows(rows, "vs_reference", *vs_reference, t);
  if (vs_truth) AddComparisonRows(rows, "vs_truth", *vs_truth, t);
  if (vs_truth_unseen) AddComparisonRows(rows, "vs_truth_unseen", *vs_truth_unseen, t);
  const Verdict verdict = JudgeMetrics(rows);
  result.all_pass = verdict.AllPass() && result.validated;
  metrics["pass"] = verdict.pass;
  metrics["validated"] = result.validated;
  metrics["all_pass"] = result.all_pass;
  metrics["provenance"] = Provenance(in.options, in.seeds);
  result.metrics = metrics;

  // report.html
  HtmlReport html;
  html.title = fmt::format("glide surface-fit report: {} on {}", in.model_name, in.cloud_name);
  html.notes = notes;
  html.notes.push_back(fmt::format("{}: {} of {} thresholded metrics pass (thresholds: docs/metrics.md). glide {} ({}).",
                                   result.all_pass ? "PASS" : "FAIL", verdict.passed, verdict.thresholded, GlideVersion(),
                                   GlideCommit()));
  html.metrics = rows;
  html.plots = FieldPlots(field, in.cloud, result.reconstruction ? &result.reconstruction->mesh : nullptr,
                          in.truth ? &*in.truth : nullptr, vs_reference ? &*vs_reference : nullptr,
                          vs_truth ? &*vs_truth : nullptr, box);
  for (const auto& extra : in.extra_plots) html.plots.push_back(extra);

  std::filesystem::create_directories(dir);
  // Render first: a missing plotly.js fails before any file is written.
  const std::string page = RenderHtml(html, in.html);
  if (result.reconstruction) WriteMeshPly(dir / "reconstruction.ply", result.reconstruction->mesh);
  WriteFileAtomically(dir / "metrics.json", [&](std::ostream& out) { out << metrics.dump(2) << '\n'; });
  WriteFileAtomically(dir / "report.html", [&](std::ostream& out) { out << page; });
  return result;
}

}  // namespace glide::report
