#include "planning/coverage.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>
#include <unordered_map>
#include <utility>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "io/error.h"
#include "surface/point_grid.h"

namespace glide {
namespace {

// The lattice (see coverage.h): a step landing within kMergeFraction h of a sample joins it;
// geodesics over edges to the samples within kGraphReach h; a projection moving a step by
// more than kMaxJump h left the sheet the step started on (across a gap, onto another face).
constexpr double kMergeFraction = 0.6;
constexpr double kGraphReach = 2.2;
constexpr double kMaxJump = 1.5;
constexpr int kDirections = 8;
// Newton projection onto the level set: iterations, and the residual accepted (above the
// float fast path's rounding of Gamma).
constexpr int kProjectionIterations = 12;
constexpr double kProjectionTolerance = 2e-5;  // [m]
// A traced pass closes on itself when it comes back within one step of its start after this many.
constexpr int kMinLoopSteps = 8;
// The stepover's slope factor |P_n e| is not taken below this (a wall seen edge-on).
constexpr double kMinSlope = 0.25;
// A disc's lattice is flooded this far beyond R (graph distances of the flood's 8-neighbour
// lattice run up to 8 % long; the second pass's distances decide membership).
constexpr double kDiscFloodFactor = 1.1;

[[nodiscard]] bool Trusted(const FieldSample& s) {
  return s.status == FieldStatus::kOk && s.space == FieldSpace::kTrusted;
}

struct Projected {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  FieldSample sample;
  bool ok = false;
};

// Newton steps y <- y - (Gamma - level) P grad / |P grad|^2 with P = I - e e^T (e = 0: the plain
// projection along the gradient; e unit: the projection within the plane e . y = const, the
// plane's offset restored first).
Projected Project(const FieldQuery& field, Eigen::Vector3d y, double level, const Eigen::Vector3d& e = {0, 0, 0},
                  const Eigen::Vector3d& origin = {0, 0, 0}, double offset = 0.0) {
  Projected best;
  double best_residual = std::numeric_limits<double>::infinity();
  const bool planar = e.squaredNorm() > 0.0;
  for (int i = 0; i <= kProjectionIterations; ++i) {
    if (planar) y -= e * (e.dot(y - origin) - offset);
    const FieldSample s = field(y);
    if (s.status == FieldStatus::kWeakGradient || !std::isfinite(s.gamma)) break;
    const double residual = std::abs(s.gamma - level);
    if (residual < best_residual) {
      best_residual = residual;
      best.x = y;
      best.sample = s;
    }
    if (residual <= 0.05 * kProjectionTolerance) break;
    const Eigen::Vector3d g = planar ? Eigen::Vector3d(s.gradient - e * e.dot(s.gradient)) : s.gradient;
    const double g2 = g.squaredNorm();
    if (!(g2 > 1e-12) || !std::isfinite(g2)) break;
    y -= (s.gamma - level) / g2 * g;
  }
  best.ok = best_residual <= kProjectionTolerance;
  return best;
}

Eigen::Vector3d Tangential(const Eigen::Vector3d& v, const Eigen::Vector3d& n) { return v - n * n.dot(v); }

// The samples of a growing lattice on a hash grid of cell h, for "is a sample within r <= h".
class LatticeGrid {
 public:
  explicit LatticeGrid(double cell) : cell_(cell) {}
  void Add(const Eigen::Vector3d& p, int index) { cells_[Key(Cell(p))].push_back(index); }
  // The nearest sample within `radius` (<= cell) of p, or -1.
  [[nodiscard]] int Nearest(const Eigen::Vector3d& p, double radius, const std::vector<Eigen::Vector3d>& points) const {
    const Eigen::Vector3i c = Cell(p);
    int best = -1;
    double best_d2 = radius * radius;
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int j : it->second) {
            const double d2 = (points[static_cast<std::size_t>(j)] - p).squaredNorm();
            if (d2 <= best_d2) best_d2 = d2, best = j;
          }
        }
      }
    }
    return best;
  }

 private:
  [[nodiscard]] Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  static std::int64_t Key(const Eigen::Vector3i& c) {
    return (static_cast<std::int64_t>(c.x() & 0x1FFFFF)) | (static_cast<std::int64_t>(c.y() & 0x1FFFFF) << 21) |
           (static_cast<std::int64_t>(c.z() & 0x1FFFFF) << 42);
  }
  double cell_;
  std::unordered_map<std::int64_t, std::vector<int>> cells_;
};

struct LatticeNode {
  Eigen::Vector3d x;
  Eigen::Vector3d n;
  Eigen::Vector3d t1;  // a tangent direction transported from the seed
  bool trusted = false;
};

void CheckPositive(double value, const char* name) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    throw InputError(fmt::format("coverage: {} = {}; expected a finite number > 0", name, value));
  }
}

}  // namespace

const char* ToString(RegionKind kind) {
  switch (kind) {
    case RegionKind::kDisc: return "disc";
    case RegionKind::kFace: return "face";
    case RegionKind::kPolygon: return "polygon";
  }
  return "unknown";
}

const char* ToString(CoveragePattern pattern) {
  return pattern == CoveragePattern::kRaster ? "raster" : "spiral";
}

void RegionSpec::Validate() const {
  if (kind == RegionKind::kDisc) CheckPositive(radius, "region radius");
  if (kind == RegionKind::kFace && !(face_angle_deg > 0.0 && face_angle_deg < 90.0)) {
    throw InputError(fmt::format("coverage: face_angle_deg = {}; expected a number in (0, 90)", face_angle_deg));
  }
  if (kind == RegionKind::kPolygon && !contains) {
    throw InputError(fmt::format("region {}: a polygon needs the capture's camera to back-project it", text));
  }
}

RegionSpec ParseRegion(const std::string& text, const std::string& what) {
  const auto bad = [&](const std::string& why) {
    return InputError(fmt::format("{} {}: {}; expected disc:R (R in metres), face, or polygon:FILE", what, text, why));
  };
  RegionSpec spec;
  spec.text = text;
  const auto colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  const std::string arg = colon == std::string::npos ? "" : text.substr(colon + 1);
  if (kind == "disc") {
    spec.kind = RegionKind::kDisc;
    std::size_t used = 0;
    double r = std::nan("");
    try {
      r = std::stod(arg, &used);
    } catch (const std::exception&) {
      throw bad("the radius is not a number");
    }
    if (used != arg.size() || !(r > 0.0) || !std::isfinite(r)) throw bad("the radius must be a number > 0");
    spec.radius = r;
  } else if (kind == "face") {
    if (colon != std::string::npos) throw bad("face takes no argument");
    spec.kind = RegionKind::kFace;
  } else if (kind == "polygon") {
    if (arg.empty()) throw bad("the polygon needs a CSV file");
    spec.kind = RegionKind::kPolygon;
  } else {
    throw bad(fmt::format("unknown region kind '{}'", kind));
  }
  return spec;
}

void CoverageOptions::Validate() const {
  CheckPositive(footprint_radius, "footprint_radius");
  if (!(stepover >= 0.0) || !std::isfinite(stepover)) {
    throw InputError(fmt::format("coverage: stepover = {}; expected a finite number >= 0 (0: the footprint radius)",
                                 stepover));
  }
  if (EffectiveStepover() > 2.0 * footprint_radius) {
    throw InputError(fmt::format("coverage: stepover {} m leaves gaps between passes: expected at most twice the "
                                 "footprint radius ({} m)",
                                 EffectiveStepover(), 2.0 * footprint_radius));
  }
  if (!raster_dir.allFinite()) throw InputError("coverage: raster_dir has a non-finite component");
  if (!(tool_radius >= 0.0) || !std::isfinite(tool_radius)) {
    throw InputError(fmt::format("coverage: tool_radius = {}; expected a finite number >= 0", tool_radius));
  }
  CheckPositive(sample_spacing, "sample_spacing");
  CheckPositive(trace_step, "trace_step");
  if (max_samples < 1) throw InputError(fmt::format("coverage: max_samples = {}; expected >= 1", max_samples));
}

nlohmann::json CoverageOptions::ToJson() const {
  return {{"footprint_radius_m", footprint_radius},
          {"stepover_m", stepover},
          {"pattern", glide::ToString(pattern)},
          {"raster_dir", {raster_dir.x(), raster_dir.y(), raster_dir.z()}},
          {"tool_radius_m", tool_radius},
          {"sample_spacing_m", sample_spacing},
          {"trace_step_m", trace_step},
          {"max_samples", max_samples}};
}

// ---------------------------------------------------------------------------------------------
// The sampled region.

struct SurfaceRegion::Impl {
  Eigen::Matrix3Xd points, normals;
  std::vector<double> geodesic;
  std::vector<std::uint8_t> inside;
  std::vector<double> inset;  // region samples: geodesic distance to the region's border [m]
  std::size_t inside_count = 0;
  double clipped_fraction = 0.0;
  double max_geodesic = 0.0;
  Eigen::Vector3d seed = Eigen::Vector3d::Zero(), seed_normal = Eigen::Vector3d::UnitZ();
  double spacing = 0.0;
  RegionSpec spec;
  std::unique_ptr<internal::PointGrid> grid;  // over points, reach kGraphReach * spacing
};

SurfaceRegion::SurfaceRegion(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SurfaceRegion::SurfaceRegion(SurfaceRegion&&) noexcept = default;
SurfaceRegion& SurfaceRegion::operator=(SurfaceRegion&&) noexcept = default;
SurfaceRegion::~SurfaceRegion() = default;
const Eigen::Matrix3Xd& SurfaceRegion::points() const { return impl_->points; }
const Eigen::Matrix3Xd& SurfaceRegion::normals() const { return impl_->normals; }
const std::vector<double>& SurfaceRegion::geodesic() const { return impl_->geodesic; }
const std::vector<std::uint8_t>& SurfaceRegion::inside() const { return impl_->inside; }
std::size_t SurfaceRegion::inside_count() const { return impl_->inside_count; }
double SurfaceRegion::clipped_fraction() const { return impl_->clipped_fraction; }
const Eigen::Vector3d& SurfaceRegion::seed() const { return impl_->seed; }
const Eigen::Vector3d& SurfaceRegion::seed_normal() const { return impl_->seed_normal; }
double SurfaceRegion::spacing() const { return impl_->spacing; }
const RegionSpec& SurfaceRegion::spec() const { return impl_->spec; }
double SurfaceRegion::max_geodesic() const { return impl_->max_geodesic; }

double SurfaceRegion::Geodesic(const Eigen::Vector3d& x) const {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index j : impl_->grid->Within(x, kGraphReach * impl_->spacing)) {
    best = std::min(best, impl_->geodesic[static_cast<std::size_t>(j)] + (impl_->points.col(j) - x).norm());
  }
  return best;
}

bool SurfaceRegion::Contains(const Eigen::Vector3d& x) const { return ContainsWithin(x, 0.0); }

bool SurfaceRegion::ContainsWithin(const Eigen::Vector3d& x, double margin) const {
  Eigen::Index nearest = -1;
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index j : impl_->grid->Within(x, 1.2 * impl_->spacing)) {
    const double d = (impl_->points.col(j) - x).squaredNorm();
    if (d < best) best = d, nearest = j;
  }
  if (nearest < 0 || !impl_->inside[static_cast<std::size_t>(nearest)]) return false;
  // A disc's rim is known exactly (its geodesic), its other borders (clipped parts) to a lattice step.
  if (impl_->spec.kind == RegionKind::kDisc) {
    return Geodesic(x) <= impl_->spec.radius - margin &&
           impl_->inset[static_cast<std::size_t>(nearest)] >= margin - impl_->spacing;
  }
  return impl_->inset[static_cast<std::size_t>(nearest)] >= margin;
}

std::vector<Eigen::Index> SurfaceRegion::Route(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                               double margin) const {
  const auto nearest_inside = [&](const Eigen::Vector3d& x) {
    Eigen::Index best = -1;
    double best_d = std::numeric_limits<double>::infinity();
    for (Eigen::Index j : impl_->grid->Within(x, kGraphReach * impl_->spacing)) {
      const double d = (impl_->points.col(j) - x).squaredNorm();
      if (impl_->inside[static_cast<std::size_t>(j)] && d < best_d) best_d = d, best = j;
    }
    return best;
  };
  const Eigen::Index from = nearest_inside(a), to = nearest_inside(b);
  if (from < 0 || to < 0) return {};
  const auto n = static_cast<std::size_t>(impl_->points.cols());
  std::vector<double> d(n, std::numeric_limits<double>::infinity());
  std::vector<Eigen::Index> previous(n, -1);
  using Item = std::pair<double, Eigen::Index>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  d[static_cast<std::size_t>(from)] = 0.0;
  queue.emplace(0.0, from);
  while (!queue.empty()) {
    const auto [di, i] = queue.top();
    queue.pop();
    if (i == to) break;
    if (di > d[static_cast<std::size_t>(i)]) continue;
    for (Eigen::Index j : impl_->grid->Within(impl_->points.col(i), kGraphReach * impl_->spacing)) {
      if (!impl_->inside[static_cast<std::size_t>(j)]) continue;
      if (j != to && impl_->inset[static_cast<std::size_t>(j)] < margin) continue;
      const double dj = di + (impl_->points.col(j) - impl_->points.col(i)).norm();
      if (dj < d[static_cast<std::size_t>(j)]) {
        d[static_cast<std::size_t>(j)] = dj;
        previous[static_cast<std::size_t>(j)] = i;
        queue.emplace(dj, j);
      }
    }
  }
  if (!std::isfinite(d[static_cast<std::size_t>(to)])) return margin > 0.0 ? Route(a, b, 0.0) : std::vector<Eigen::Index>{};
  std::vector<Eigen::Index> route;
  for (Eigen::Index i = to; i >= 0; i = previous[static_cast<std::size_t>(i)]) route.push_back(i);
  std::reverse(route.begin(), route.end());
  return route;
}

namespace {

// Whether a sample at (x, n) is one the region asks for, trusted or not (its geodesic known).
bool Wanted(const RegionSpec& spec, const Eigen::Vector3d& x, const Eigen::Vector3d& n, double geodesic,
            const Eigen::Vector3d& seed_normal) {
  switch (spec.kind) {
    case RegionKind::kDisc: return geodesic <= spec.radius;
    case RegionKind::kFace:
      return n.dot(seed_normal) >= std::cos(spec.face_angle_deg * std::numbers::pi / 180.0) &&
             (!spec.contains || spec.contains(x, n));
    case RegionKind::kPolygon: return spec.contains(x, n);
  }
  return false;
}

// Dijkstra from the `sources` over edges to every node within `reach` (only through nodes
// `through` admits; empty: all).
// `start` holds each source's starting distance (empty: 0).
std::vector<double> GraphGeodesic(const Eigen::Matrix3Xd& points, const internal::PointGrid& grid, double reach,
                                  const std::vector<Eigen::Index>& sources,
                                  const std::vector<std::uint8_t>& through = {},
                                  const std::vector<double>& start = {}) {
  std::vector<double> d(static_cast<std::size_t>(points.cols()), std::numeric_limits<double>::infinity());
  using Item = std::pair<double, Eigen::Index>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (std::size_t k = 0; k < sources.size(); ++k) {
    const double d0 = start.empty() ? 0.0 : start[k];
    d[static_cast<std::size_t>(sources[k])] = d0;
    queue.emplace(d0, sources[k]);
  }
  while (!queue.empty()) {
    const auto [di, i] = queue.top();
    queue.pop();
    if (di > d[static_cast<std::size_t>(i)]) continue;
    for (Eigen::Index j : grid.Within(points.col(i), reach)) {
      if (!through.empty() && !through[static_cast<std::size_t>(j)]) continue;
      const double dj = di + (points.col(j) - points.col(i)).norm();
      if (dj < d[static_cast<std::size_t>(j)]) {
        d[static_cast<std::size_t>(j)] = dj;
        queue.emplace(dj, j);
      }
    }
  }
  return d;
}

}  // namespace

SurfaceRegion SampleRegion(const FieldQuery& field, const Eigen::Vector3d& seed, const RegionSpec& spec,
                           const CoverageOptions& options) {
  spec.Validate();
  options.Validate();
  const double h = options.sample_spacing, level = options.tool_radius;
  const Projected start = Project(field, seed, level);
  if (!start.ok || !Trusted(start.sample)) {
    throw InputError(fmt::format("region {}: its seed {} does not project onto the field's trusted surface", spec.text,
                                 internal::FormatPoint(seed)));
  }
  const Eigen::Vector3d n0 = start.sample.normal;
  const double flood_limit = spec.kind == RegionKind::kDisc ? kDiscFloodFactor * spec.radius + 2.0 * h
                                                            : std::numeric_limits<double>::infinity();
  const double cos_face = std::cos(spec.face_angle_deg * std::numbers::pi / 180.0);

  // 1. The flood: a lattice grown in eight tangent directions, ordered by its own graph distance.
  std::vector<LatticeNode> nodes;
  std::vector<Eigen::Vector3d> positions;
  std::vector<double> d1;
  LatticeGrid lattice(h);
  const auto add = [&](const Projected& p, const Eigen::Vector3d& t1, double distance) {
    const Eigen::Vector3d n = p.sample.normal;
    Eigen::Vector3d t = Tangential(t1, n);
    t = t.norm() > 1e-9 ? Eigen::Vector3d(t.normalized()) : internal::AnyOrthogonal(n);
    nodes.push_back({p.x, n, t, Trusted(p.sample)});
    positions.push_back(p.x);
    d1.push_back(distance);
    lattice.Add(p.x, static_cast<int>(nodes.size()) - 1);
    if (static_cast<int>(nodes.size()) > options.max_samples) {
      throw InputError(fmt::format("region {}: more than {} lattice samples at {} m spacing; raise the sample spacing "
                                   "or choose a smaller region",
                                   spec.text, options.max_samples, h));
    }
  };
  add(start, internal::AnyOrthogonal(n0), 0.0);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  queue.emplace(0.0, 0);
  while (!queue.empty()) {
    const auto [d, i] = queue.top();
    queue.pop();
    if (d > d1[static_cast<std::size_t>(i)]) continue;
    const LatticeNode node = nodes[static_cast<std::size_t>(i)];
    if (d > flood_limit) continue;
    if (spec.kind == RegionKind::kFace &&
        !(node.trusted && node.n.dot(n0) >= cos_face && (!spec.contains || spec.contains(node.x, node.n)))) {
      continue;
    }
    if (spec.kind == RegionKind::kPolygon && !spec.contains(node.x, node.n)) continue;
    const Eigen::Vector3d t2 = node.n.cross(node.t1);
    for (int k = 0; k < kDirections; ++k) {
      const double a = 2.0 * std::numbers::pi * k / kDirections;
      const Projected p = Project(field, node.x + h * (std::cos(a) * node.t1 + std::sin(a) * t2), level);
      if (!p.ok) continue;
      const double step = (p.x - node.x).norm();
      if (step > kMaxJump * h) continue;
      const int j = lattice.Nearest(p.x, kMergeFraction * h, positions);
      if (j >= 0) {
        if (d + step < d1[static_cast<std::size_t>(j)]) {
          d1[static_cast<std::size_t>(j)] = d + step;
          queue.emplace(d + step, j);
        }
        continue;
      }
      add(p, node.t1, d + step);
      queue.emplace(d + step, static_cast<int>(nodes.size()) - 1);
    }
  }

  // 2. Geodesics over the radius graph; membership; what was clipped.
  auto impl = std::make_unique<SurfaceRegion::Impl>();
  impl->spec = spec;
  impl->spacing = h;
  impl->seed = start.x;
  impl->seed_normal = n0;
  const auto count = static_cast<Eigen::Index>(nodes.size());
  impl->points.resize(3, count);
  impl->normals.resize(3, count);
  for (Eigen::Index i = 0; i < count; ++i) {
    impl->points.col(i) = nodes[static_cast<std::size_t>(i)].x;
    impl->normals.col(i) = nodes[static_cast<std::size_t>(i)].n;
  }
  impl->grid = std::make_unique<internal::PointGrid>(impl->points, kGraphReach * h);
  impl->geodesic = GraphGeodesic(impl->points, *impl->grid, kGraphReach * h, {0});
  impl->inside.assign(nodes.size(), 0);
  std::size_t wanted = 0, clipped = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    if (!Wanted(spec, nodes[i].x, nodes[i].n, impl->geodesic[i], n0)) continue;
    ++wanted;
    if (!nodes[i].trusted) {
      ++clipped;
      continue;
    }
    impl->inside[i] = 1;
    ++impl->inside_count;
    impl->max_geodesic = std::max(impl->max_geodesic, impl->geodesic[i]);
  }
  impl->clipped_fraction = wanted > 0 ? static_cast<double>(clipped) / static_cast<double>(wanted) : 0.0;
  // The inset: geodesic distance from the border. The border samples are the region samples
  // with a sample outside the region within 1.5 h; the border itself lies between the two, so
  // each starts at half the distance to its nearest outside sample.
  std::vector<Eigen::Index> border;
  std::vector<double> border_inset;
  for (Eigen::Index i = 0; i < count; ++i) {
    if (!impl->inside[static_cast<std::size_t>(i)]) continue;
    double nearest_outside = std::numeric_limits<double>::infinity();
    for (Eigen::Index j : impl->grid->Within(impl->points.col(i), kMaxJump * h)) {
      if (!impl->inside[static_cast<std::size_t>(j)]) {
        nearest_outside = std::min(nearest_outside, (impl->points.col(j) - impl->points.col(i)).norm());
      }
    }
    if (std::isfinite(nearest_outside)) {
      border.push_back(i);
      border_inset.push_back(0.5 * nearest_outside);
    }
  }
  impl->inset = GraphGeodesic(impl->points, *impl->grid, kGraphReach * h, border, impl->inside, border_inset);
  if (impl->inside_count < 2) {
    throw InputError(fmt::format("region {}: no trusted surface around the seed {}", spec.text,
                                 internal::FormatPoint(start.x)));
  }
  return SurfaceRegion(std::move(impl));
}

// ---------------------------------------------------------------------------------------------
// The path.

namespace {

using Polyline = std::vector<Eigen::Vector3d>;

struct PathBuilder {
  const FieldQuery& field;
  const SurfaceRegion& region;
  const CoverageOptions& options;
  double end_margin = 0.0;  // passes end this far inside the region's border [m]
  CoveragePath path;

  void Append(const Eigen::Vector3d& x, TrajectoryPhase phase) {
    const double s = path.points.empty() ? 0.0 : path.arc_length.back() + (x - path.points.back()).norm();
    if (!path.points.empty() && (x - path.points.back()).norm() < 1e-9) return;
    path.points.push_back(x);
    path.phases.push_back(phase);
    path.arc_length.push_back(s);
  }

  // Steps from the path's end to b on the surface (a turn), then appends the pass.
  void AddPass(const Polyline& pass) {
    if (pass.empty()) return;
    if (!path.points.empty()) Turn(path.points.back(), pass.front());
    const double before = path.length();
    for (const Eigen::Vector3d& x : pass) Append(x, TrajectoryPhase::kContact);
    path.pass_length_m += path.length() - before;
    ++path.passes;
  }

  // A turn from a to b: stepped straight across in the tangent plane when that stays on
  // trusted surface inside the region, else along the shortest path through the region's
  // samples (around a hole, along a concave border).
  void Turn(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    Polyline straight;
    if (StraightTurn(a, b, straight)) {
      for (const Eigen::Vector3d& x : straight) Append(x, TrajectoryPhase::kTurn);
      return;
    }
    const std::vector<Eigen::Index> route = region.Route(a, b, end_margin);
    if (route.empty()) {
      throw InputError(fmt::format("region {}: no way from {} to {} over the region's trusted surface",
                                   region.spec().text, internal::FormatPoint(a), internal::FormatPoint(b)));
    }
    Eigen::Vector3d from = a;
    std::vector<Eigen::Vector3d> corners;
    for (Eigen::Index j : route) corners.push_back(region.points().col(j));
    corners.push_back(b);
    for (const Eigen::Vector3d& to : corners) {
      const int pieces = std::max(1, static_cast<int>(std::ceil((to - from).norm() / options.trace_step)));
      for (int k = 1; k <= pieces; ++k) {
        const Eigen::Vector3d y = from + (to - from) * (static_cast<double>(k) / pieces);
        const Projected p = Project(field, y, options.tool_radius);
        Append(p.ok && Trusted(p.sample) ? p.x : y, TrajectoryPhase::kTurn);
      }
      from = to;
    }
  }

  bool StraightTurn(const Eigen::Vector3d& a, const Eigen::Vector3d& b, Polyline& out) const {
    const double step = options.trace_step;
    Eigen::Vector3d x = a;
    const int limit = static_cast<int>(10.0 * (b - a).norm() / step) + 10;
    for (int k = 0; k < limit && (b - x).norm() > step; ++k) {
      const FieldSample s = field(x);
      const Eigen::Vector3d dir = Tangential(b - x, s.normal);
      if (dir.norm() < 1e-12) return false;
      const Projected p = Project(field, x + step * dir.normalized(), options.tool_radius);
      if (!p.ok || !Trusted(p.sample) || !region.Contains(p.x)) return false;
      x = p.x;
      out.push_back(x);
    }
    return (b - x).norm() <= step;
  }
};

// The region's longest axis in the seed's tangent plane (principal axis of the region samples).
Eigen::Vector3d LongestAxis(const SurfaceRegion& region) {
  const Eigen::Vector3d n0 = region.seed_normal();
  const Eigen::Vector3d t1 = internal::AnyOrthogonal(n0), t2 = n0.cross(t1);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (Eigen::Index i = 0; i < region.points().cols(); ++i) {
    if (!region.inside()[static_cast<std::size_t>(i)]) continue;
    const Eigen::Vector3d d = region.points().col(i) - region.seed();
    const Eigen::Vector2d uv(d.dot(t1), d.dot(t2));
    cov += uv * uv.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> solver(cov);
  const Eigen::Vector2d major = solver.eigenvectors().col(1);
  return (major.x() * t1 + major.y() * t2).normalized();
}

// One plane's pass through x0 in both directions, to where it leaves the region or closes.
Polyline TracePlane(PathBuilder& b, const Eigen::Vector3d& x0, const Eigen::Vector3d& e, double offset, bool& closed) {
  const double step = b.options.trace_step;
  const Eigen::Vector3d& origin = b.region.seed();
  // A pass is at most a loop around the region's widest geodesic circle, twice over.
  const int limit = 100 + static_cast<int>(4.0 * std::numbers::pi * (b.region.max_geodesic() + b.region.spacing()) / step);
  closed = false;
  std::vector<Polyline> halves(2);
  for (int side = 0; side < 2 && !closed; ++side) {
    Eigen::Vector3d x = x0;
    Eigen::Vector3d t = b.field(x0).normal.cross(e).normalized() * (side == 0 ? 1.0 : -1.0);
    for (int k = 0; k < limit; ++k) {
      const Eigen::Vector3d n = b.field(x).normal;
      Eigen::Vector3d tk = n.cross(e);
      if (tk.norm() < 1e-9) break;
      tk.normalize();
      if (tk.dot(t) < 0.0) tk = -tk;
      t = tk;
      const Projected p = Project(b.field, x + step * t, b.options.tool_radius, e, origin, offset);
      if (!p.ok || !Trusted(p.sample) || (p.x - x).norm() > 2.0 * step || !b.region.ContainsWithin(p.x, b.end_margin)) {
        break;
      }
      x = p.x;
      if (side == 0 && k >= kMinLoopSteps && (x - x0).norm() < step) {
        closed = true;
        break;
      }
      halves[static_cast<std::size_t>(side)].push_back(x);
    }
  }
  Polyline pass(halves[1].rbegin(), halves[1].rend());
  pass.push_back(x0);
  pass.insert(pass.end(), halves[0].begin(), halves[0].end());
  return pass;
}

void PlanRaster(PathBuilder& b) {
  const SurfaceRegion& region = b.region;
  const Eigen::Vector3d n0 = region.seed_normal();
  Eigen::Vector3d d;
  if (b.options.raster_dir.norm() > 0.0) {
    d = Tangential(b.options.raster_dir.normalized(), n0);
    if (d.norm() < 0.1) {
      throw InputError(fmt::format("region {}: the raster direction is (nearly) along the surface's normal at the "
                                   "target; give a direction across the surface",
                                   region.spec().text));
    }
    d.normalize();
  } else {
    d = LongestAxis(region);
  }
  b.path.raster_dir = d;
  const Eigen::Vector3d e = n0.cross(d).normalized();
  const double s = b.options.EffectiveStepover();
  const Eigen::Matrix3Xd& pts = region.points();
  const auto n = static_cast<std::size_t>(pts.cols());
  // The planes span the part of the region a pass may run in (end_margin inside its border),
  // the outermost min(h, end_margin) inside that, so their passes have length; a region point
  // is then at most end_margin + min(h, end_margin) <= W from a pass.
  std::vector<double> u(n);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t i = 0; i < n; ++i) {
    u[i] = e.dot(pts.col(static_cast<Eigen::Index>(i)) - region.seed());
    if (!region.inside()[i] || !region.ContainsWithin(pts.col(static_cast<Eigen::Index>(i)), b.end_margin)) continue;
    lo = std::min(lo, u[i]);
    hi = std::max(hi, u[i]);
  }
  if (!(lo <= hi)) {
    throw InputError(fmt::format("region {}: narrower than the footprint: no pass fits {:.1f} mm inside its border",
                                 region.spec().text, b.end_margin * 1e3));
  }
  const double margin = std::min(region.spacing(), b.end_margin);
  // The planes' offsets: the stepover measured on the surface at most s.
  std::vector<double> offsets;
  double o = lo + margin;
  if (o > hi - margin) o = 0.5 * (lo + hi);
  for (;;) {
    offsets.push_back(o);
    if (o >= hi - margin) break;
    double slope = 1.0;
    for (std::size_t i = 0; i < n; ++i) {
      if (region.inside()[i] && u[i] >= o && u[i] <= o + s) {
        const double ne = region.normals().col(static_cast<Eigen::Index>(i)).dot(e);
        slope = std::min(slope, std::sqrt(std::max(0.0, 1.0 - ne * ne)));
      }
    }
    o = std::min(o + s * std::max(slope, kMinSlope), hi - margin);
  }

  // Each plane's passes, seeded from the region samples next to it, ordered boustrophedon-wise.
  bool forward = true;
  for (double offset : offsets) {
    std::vector<std::uint8_t> used(n, 0);
    std::vector<Polyline> passes;
    std::vector<bool> loops;
    for (std::size_t i = 0; i < n; ++i) {
      if (!region.inside()[i] || used[i] || std::abs(u[i] - offset) > 0.75 * region.spacing()) continue;
      used[i] = 1;
      const Projected x0 = Project(b.field, pts.col(static_cast<Eigen::Index>(i)), b.options.tool_radius, e,
                                   region.seed(), offset);
      if (!x0.ok || !Trusted(x0.sample) || !region.ContainsWithin(x0.x, b.end_margin)) continue;
      bool closed = false;
      Polyline pass = TracePlane(b, x0.x, e, offset, closed);
      for (std::size_t j = 0; j < n; ++j) {
        if (used[j] || std::abs(u[j] - offset) > region.spacing()) continue;
        for (const Eigen::Vector3d& x : pass) {
          if ((pts.col(static_cast<Eigen::Index>(j)) - x).squaredNorm() <= region.spacing() * region.spacing()) {
            used[j] = 1;
            break;
          }
        }
      }
      if (pass.size() < 2) continue;
      if (d.dot(pass.back() - pass.front()) < 0.0) std::reverse(pass.begin(), pass.end());
      passes.push_back(std::move(pass));
      loops.push_back(closed);
    }
    std::vector<std::size_t> order(passes.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t c) {
      const double da = d.dot(passes[a].front()), dc = d.dot(passes[c].front());
      return forward ? da < dc : da > dc;
    });
    for (std::size_t k : order) {
      Polyline& pass = passes[k];
      if (loops[k] && !b.path.points.empty()) {
        // A closed pass starts at its vertex nearest the path's end.
        std::size_t nearest = 0;
        for (std::size_t j = 1; j < pass.size(); ++j) {
          if ((pass[j] - b.path.points.back()).squaredNorm() < (pass[nearest] - b.path.points.back()).squaredNorm()) {
            nearest = j;
          }
        }
        std::rotate(pass.begin(), pass.begin() + static_cast<std::ptrdiff_t>(nearest), pass.end());
        pass.push_back(pass.front());
      } else if (!forward) {
        std::reverse(pass.begin(), pass.end());
      }
      b.AddPass(pass);
    }
    forward = !forward;
  }
}

void PlanSpiral(PathBuilder& b) {
  const SurfaceRegion& region = b.region;
  const double step = b.options.trace_step, s = b.options.EffectiveStepover();
  // The rim turn runs half a lattice step inside the passes' limit R - margin, so it stays within it.
  const double stop = std::max(0.0, region.max_geodesic() - b.end_margin - 0.5 * region.spacing());
  const Eigen::Vector3d c = region.seed();
  Eigen::Vector3d heading = LongestAxis(region);
  b.path.raster_dir = heading;
  Polyline piece{c};
  Eigen::Vector3d x = c;
  // The spiral's length to the stop radius: the area over the stepover, with room for a curved surface.
  const double area = static_cast<double>(region.inside_count()) * region.spacing() * region.spacing();
  const int limit = static_cast<int>(4.0 * area / (s * step)) + 1000;
  // The spiral's heading at y: c + (S / (2 pi rho)) r, normalised.
  // After reaching the stop radius, one more turn at that radius (a = 0) so that the whole rim
  // lies within the footprint.
  bool rim = false;
  double rim_turned = 0.0;
  const Eigen::Vector3d t1 = internal::AnyOrthogonal(region.seed_normal()), t2 = region.seed_normal().cross(t1);
  const auto angle_of = [&](const Eigen::Vector3d& y) { return std::atan2((y - c).dot(t2), (y - c).dot(t1)); };
  const auto heading_at = [&](const Eigen::Vector3d& y) {
    const Eigen::Vector3d n = b.field(y).normal;
    Eigen::Vector3d r = Tangential(y - c, n);
    if (r.norm() < 1e-9) r = Tangential(heading, n);
    r.normalize();
    const double a = rim ? 0.0 : s / (2.0 * std::numbers::pi * std::max((y - c).norm(), 1e-6));
    return Eigen::Vector3d((n.cross(r) + a * r).normalized());
  };
  for (int k = 0; k < limit; ++k) {
    // The midpoint rule: a plain step along the tangent drifts outward by step^2 / (2 rho) per
    // step, which widens every turn of the spiral by pi step (3 mm at 1 mm steps).
    heading = heading_at(x + 0.5 * step * heading_at(x));
    const Projected p = Project(b.field, x + step * heading, b.options.tool_radius);
    if (!p.ok || (p.x - x).norm() > 2.0 * step) break;
    if (rim) {
      rim_turned += std::abs(std::remainder(angle_of(p.x) - angle_of(x), 2.0 * std::numbers::pi));
      if (rim_turned >= 2.0 * std::numbers::pi) break;
    }
    x = p.x;
    if (!rim && region.Geodesic(x) >= stop) rim = true;
    if (Trusted(p.sample) && region.ContainsWithin(x, b.end_margin)) {
      piece.push_back(x);
    } else if (!piece.empty()) {
      if (piece.size() >= 2) b.AddPass(piece);
      piece.clear();
    }
  }
  if (piece.size() >= 2) b.AddPass(piece);
}

}  // namespace

CoveragePath PlanCoveragePath(const FieldQuery& field, const SurfaceRegion& region, const CoverageOptions& options) {
  options.Validate();
  // Passes end half a footprint inside the border: the footprint reaches the border, the pad
  // centre stays inside. A face's border is the workpiece's edge, known only to the data's
  // spacing and rounded off by the field (its normal tilts toward the edge's other side within
  // a few millimetres of it: a pad pressed along it there slides over the edge); a face's
  // passes end half a lattice step further in.
  const double margin = 0.5 * std::min(options.footprint_radius, options.EffectiveStepover()) +
                        (region.spec().kind == RegionKind::kFace ? 0.5 * region.spacing() : 0.0);
  PathBuilder b{field, region, options, margin, {}};
  if (options.pattern == CoveragePattern::kRaster) {
    PlanRaster(b);
  } else {
    if (region.spec().kind != RegionKind::kDisc) {
      throw InputError(fmt::format("region {}: a spiral covers a disc around the target; use the raster pattern for a "
                                   "{} region",
                                   region.spec().text, ToString(region.spec().kind)));
    }
    PlanSpiral(b);
  }
  if (b.path.points.size() < 2) {
    throw InputError(fmt::format("region {}: no coverage pass could be laid on the surface", region.spec().text));
  }
  return std::move(b.path);
}

}  // namespace glide
