#include "apps/pipeline/run_report.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace glide {
namespace {

using nlohmann::json;

double Short(double v) { return std::round(v * 1e5) / 1e5; }

json Axis(const char* title) { return {{"title", {{"text", title}}}}; }

}  // namespace

report::PlotSpec DepthFramePlot(const DepthImage& depth) {
  report::PlotSpec p;
  p.id = "depth";
  p.title = "Depth frame [mm] (0: no reading)";
  // At most ~256 columns: plenty to see the frame, small enough to keep the page light.
  const int step = std::max(1, (depth.width + 255) / 256);
  json rows = json::array();
  for (int v = 0; v < depth.height; v += step) {
    json row = json::array();
    for (int u = 0; u < depth.width; u += step) {
      const auto d = depth.at(u, v);
      row.push_back(d == 0 ? json(nullptr) : json(d));
    }
    rows.push_back(std::move(row));
  }
  p.data.push_back({{"type", "heatmap"}, {"z", rows}, {"colorscale", "Viridis"}, {"x0", 0}, {"dx", step}, {"y0", 0},
                    {"dy", step}, {"colorbar", {{"title", {{"text", "depth [mm]"}}}}}});
  p.layout = {{"yaxis", {{"autorange", "reversed"}, {"scaleanchor", "x"}, {"title", {{"text", "v [px]"}}}}},
              {"xaxis", Axis("u [px]")},
              {"margin", {{"t", 30}}}};
  return p;
}

report::PlotSpec FieldSlicePlot(const Lmds<DistanceField>& lmds, const std::vector<TrajectorySample>& plan,
                                const Eigen::Vector3d& start) {
  // The plane holds x0 and x* and the vertical (base z): axis s along the horizontal
  // direction from x0 to x*, axis z up.
  const Eigen::Vector3d target = lmds.target();
  Eigen::Vector3d along = target - start;
  along.z() = 0.0;
  if (along.norm() < 1e-6) along = Eigen::Vector3d::UnitX();
  along.normalize();
  const double s_target = along.dot(target - start);
  const double s_min = std::min(0.0, s_target) - 0.03, s_max = std::max(0.0, s_target) + 0.03;
  const double z_min = std::min(start.z(), target.z()) - 0.03, z_max = std::max(start.z(), target.z()) + 0.02;
  auto point = [&](double s, double z) {
    Eigen::Vector3d x = start + s * along;
    x.z() = z;
    return x;
  };
  report::PlotSpec p;
  p.id = "lmds_slice";
  p.title = "Gamma and the LMDS velocity g(x) on the vertical plane through x0 and x* (the paper's Figure 4)";
  const int ns = 120, nz = 70;
  std::vector<double> ss, zs;
  for (int i = 0; i < ns; ++i) ss.push_back(Short(s_min + (s_max - s_min) * i / (ns - 1)));
  for (int k = 0; k < nz; ++k) zs.push_back(Short(z_min + (z_max - z_min) * k / (nz - 1)));
  json grid = json::array();
  for (double z : zs) {
    json row = json::array();
    for (double s : ss) {
      const FieldSample f = lmds.field().Evaluate(point(s, z));
      row.push_back(f.status == FieldStatus::kOutsideTrustedRegion ? json(nullptr)
                                                                   : json(std::round(f.gamma * 1e5) / 1e2));
    }
    grid.push_back(std::move(row));
  }
  p.data.push_back({{"type", "contour"}, {"x", ss}, {"y", zs}, {"z", grid}, {"colorscale", "RdBu"},
                    {"reversescale", true}, {"zmid", 0.0}, {"name", "Gamma [mm]"},
                    {"contours", {{"coloring", "heatmap"}, {"showlabels", true}}},
                    {"colorbar", {{"title", {{"text", "Gamma [mm]"}}}}}});
  // Arrows of g(x), as short line segments with a marker at the head.
  json ax = json::array(), az = json::array();
  const double arrow = 0.006;  // [m] drawn length
  for (int i = 0; i < 16; ++i) {
    for (int k = 0; k < 10; ++k) {
      const double s = s_min + (s_max - s_min) * (i + 0.5) / 16, z = z_min + (z_max - z_min) * (k + 0.5) / 10;
      const LmdsState g = lmds.Evaluate(point(s, z));
      if (g.status != LmdsStatus::kOk || g.field.gamma < 0.0) continue;
      Eigen::Vector2d d(along.dot(g.velocity), g.velocity.z());
      if (d.norm() < 1e-9) continue;
      d = d.normalized() * arrow;
      ax.push_back(Short(s));
      az.push_back(Short(z));
      ax.push_back(Short(s + d.x()));
      az.push_back(Short(z + d.y()));
      ax.push_back(nullptr);
      az.push_back(nullptr);
    }
  }
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", ax}, {"y", az}, {"name", "g(x) direction"},
                    {"line", {{"color", "#222222"}, {"width", 1}}}});
  json px = json::array(), pz = json::array();
  const std::size_t stride = std::max<std::size_t>(1, plan.size() / 600);
  for (std::size_t i = 0; i < plan.size(); i += stride) {
    px.push_back(Short(along.dot(plan[i].x - start)));
    pz.push_back(Short(plan[i].x.z()));
  }
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", px}, {"y", pz}, {"name", "planned path"},
                    {"line", {{"color", "#e07b39"}, {"width", 3}}}});
  p.data.push_back({{"type", "scatter"}, {"mode", "markers"}, {"x", {0.0, Short(s_target)}},
                    {"y", {Short(start.z()), Short(target.z())}}, {"name", "x0, x*"},
                    {"marker", {{"size", 9}, {"color", "#000000"}}}});
  p.layout = {{"xaxis", Axis("along x0 -> x* [m]")},
              {"yaxis", {{"title", {{"text", "z [m]"}}}, {"scaleanchor", "x"}}},
              {"margin", {{"t", 30}}}};
  p.caption = "The path is the plan's projection on this plane; it leaves the plane where the surface bends it.";
  return p;
}

report::PlotSpec TrajectoryPlot(const TriangleMesh& surface, const std::vector<TrajectorySample>& plan,
                                const std::vector<control::SimulationTick>& executed) {
  report::PlotSpec p;
  p.id = "trajectory3d";
  p.title = "The trajectory over the surface (the paper's Figures 3 and 8)";
  p.is_3d = true;
  json vx = json::array(), vy = json::array(), vz = json::array(), fi = json::array(), fj = json::array(),
       fk = json::array();
  for (Eigen::Index v = 0; v < surface.vertices.cols(); ++v) {
    vx.push_back(Short(surface.vertices(0, v)));
    vy.push_back(Short(surface.vertices(1, v)));
    vz.push_back(Short(surface.vertices(2, v)));
  }
  for (Eigen::Index f = 0; f < surface.triangles.cols(); ++f) {
    fi.push_back(surface.triangles(0, f));
    fj.push_back(surface.triangles(1, f));
    fk.push_back(surface.triangles(2, f));
  }
  p.data.push_back({{"type", "mesh3d"}, {"x", vx}, {"y", vy}, {"z", vz}, {"i", fi}, {"j", fj}, {"k", fk},
                    {"color", "#b0b0b0"}, {"opacity", 0.6}, {"name", "surface"}, {"showlegend", true}});
  auto line = [](const std::vector<Eigen::Vector3d>& points, const char* name, const char* colour) {
    json x = json::array(), y = json::array(), z = json::array();
    const std::size_t stride = std::max<std::size_t>(1, points.size() / 1500);
    for (std::size_t i = 0; i < points.size(); i += stride) {
      x.push_back(Short(points[i].x()));
      y.push_back(Short(points[i].y()));
      z.push_back(Short(points[i].z()));
    }
    return json{{"type", "scatter3d"}, {"mode", "lines"}, {"x", x},  {"y", y}, {"z", z}, {"name", name},
                {"line", {{"color", colour}, {"width", 5}}}};
  };
  std::vector<Eigen::Vector3d> planned, done;
  for (const auto& s : plan) planned.push_back(s.x);
  for (const auto& t : executed) done.push_back(t.position);
  p.data.push_back(line(planned, "planned", "#e07b39"));
  if (!done.empty()) p.data.push_back(line(done, "executed (simulated)", "#1f77b4"));
  p.layout = {{"scene", {{"aspectmode", "data"}, {"xaxis", Axis("x [m]")}, {"yaxis", Axis("y [m]")}, {"zaxis", Axis("z [m]")}}},
              {"margin", {{"l", 0}, {"r", 0}, {"t", 30}, {"b", 0}}}};
  return p;
}

report::PlotSpec CoveragePlot(const CoverageMetrics& coverage, const std::vector<control::SimulationTick>& executed) {
  report::PlotSpec p;
  p.id = "coverage3d";
  p.title = "Coverage of the region: dwell per unit area, and the force along the path";
  p.is_3d = true;
  // At most ~6000 region samples and ~3000 path points keep the page light.
  json x = json::array(), y = json::array(), z = json::array(), c = json::array();
  const auto n = static_cast<std::size_t>(coverage.region_points.cols());
  const std::size_t stride = std::max<std::size_t>(1, n / 6000);
  for (std::size_t i = 0; i < n; i += stride) {
    const auto col = static_cast<Eigen::Index>(i);
    x.push_back(Short(coverage.region_points(0, col)));
    y.push_back(Short(coverage.region_points(1, col)));
    z.push_back(Short(coverage.region_points(2, col)));
    c.push_back(std::round(coverage.dwell[i] * 10.0) / 10.0);
  }
  p.data.push_back({{"type", "scatter3d"}, {"mode", "markers"}, {"x", x}, {"y", y}, {"z", z}, {"name", "region"},
                    {"marker", {{"size", 2}, {"color", c}, {"colorscale", "Viridis"},
                                {"colorbar", {{"title", {{"text", "dwell [s/m^2]"}}}, {"x", 1.0}}}}}});
  json px = json::array(), py = json::array(), pz = json::array(), f = json::array();
  std::vector<const control::SimulationTick*> touching;
  for (const auto& tick : executed) {
    if (tick.f_true > 0.0) touching.push_back(&tick);
  }
  const std::size_t path_stride = std::max<std::size_t>(1, touching.size() / 3000);
  for (std::size_t i = 0; i < touching.size(); i += path_stride) {
    px.push_back(Short(touching[i]->position.x()));
    py.push_back(Short(touching[i]->position.y()));
    pz.push_back(Short(touching[i]->position.z()));
    f.push_back(std::round(touching[i]->f_true * 1e3) / 1e3);
  }
  p.data.push_back({{"type", "scatter3d"}, {"mode", "markers"}, {"x", px}, {"y", py}, {"z", pz},
                    {"name", "in contact (force)"},
                    {"marker", {{"size", 2}, {"color", f}, {"colorscale", "RdBu"}, {"reversescale", true},
                                {"colorbar", {{"title", {{"text", "force [N]"}}}, {"x", 1.12}}}}}});
  p.layout = {{"scene", {{"aspectmode", "data"}, {"xaxis", Axis("x [m]")}, {"yaxis", Axis("y [m]")}, {"zaxis", Axis("z [m]")}}},
              {"margin", {{"l", 0}, {"r", 0}, {"t", 30}, {"b", 0}}}};
  p.caption = fmt::format("{:.1f} % of the region covered (within the footprint of a contact), {:.1f} % of the contact "
                          "samples outside it; dwell mean {:.0f} s/m^2, coefficient of variation {:.2f}.",
                          100.0 * coverage.covered_fraction, 100.0 * coverage.outside_fraction, coverage.dwell_mean,
                          coverage.dwell_cv);
  return p;
}

report::PlotSpec ForcePlot(const std::vector<control::SimulationTick>& ticks, double band_N) {
  report::PlotSpec p;
  p.id = "force";
  p.title = "Contact force over time (the paper's Figure 9)";
  json t = json::array(), ft = json::array(), fm = json::array(), lo = json::array(), hi = json::array();
  for (const auto& tick : ticks) {
    t.push_back(Short(tick.t));
    ft.push_back(std::round(tick.f_true * 1e3) / 1e3);
    fm.push_back(std::isfinite(tick.f_measured) ? json(std::round(tick.f_measured * 1e3) / 1e3) : json(nullptr));
    lo.push_back(tick.f_desired - band_N);
    hi.push_back(tick.f_desired + band_N);
  }
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", t}, {"y", lo}, {"name", "band"},
                    {"line", {{"color", "rgba(44,160,44,0.3)"}, {"width", 0}}}, {"showlegend", false}});
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", t}, {"y", hi}, {"name", "desired +/- band"},
                    {"fill", "tonexty"}, {"fillcolor", "rgba(44,160,44,0.2)"}, {"line", {{"width", 0}}}});
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", t}, {"y", fm}, {"name", "measured"},
                    {"line", {{"color", "#aaaaaa"}, {"width", 1}}}});
  p.data.push_back({{"type", "scatter"}, {"mode", "lines"}, {"x", t}, {"y", ft}, {"name", "true"},
                    {"line", {{"color", "#1f77b4"}, {"width", 2}}}});
  p.layout = {{"xaxis", Axis("t [s]")}, {"yaxis", Axis("force, compressive [N]")}, {"margin", {{"t", 30}}}};
  p.caption = "Desired force with the paper's +/-1.5 N band; the metrics use the true force.";
  return p;
}

}  // namespace glide
