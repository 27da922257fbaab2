#include "planning/run_points.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "io/error.h"
#include "planning/lmds.h"
#include "surface/training_set.h"

namespace glide {
namespace {

// Neighbourhood of the border test, in median point spacings.
constexpr double kNeighbourSpacings = 3.0;
// A face point whose neighbours leave an angular gap wider than this around its normal is on
// the border (an interior point of a sampled surface has neighbours all around).
constexpr double kMaxGapRad = M_PI / 2.0;
// Face points whose inset is within this of the best are ties [m].
constexpr double kTie = 0.001;
// The chord from a start's foot to the target is sampled every kChordStep; each sample needs a
// face point within kChordReach (a chord of 14 cm over a face of 25 cm radius sags 1 cm below it).
constexpr double kChordStep = 0.005;   // [m]
constexpr double kChordReach = 0.012;  // [m]

void Check(double value, const char* name, double lo, bool lo_open) {
  if (!std::isfinite(value) || value < lo || (lo_open && value == lo)) {
    throw InputError(fmt::format("run points: {} = {}; expected a finite value {} {}", name, value,
                                 lo_open ? ">" : ">=", lo));
  }
}

// Points on a hash grid of cell `cell`, for radius searches of at most `cell`.
class PointGrid {
 public:
  PointGrid(const Eigen::Matrix3Xd& points, double cell) : points_(points), cell_(cell) {
    for (Eigen::Index i = 0; i < points.cols(); ++i) cells_[Key(Cell(points.col(i)))].push_back(i);
  }
  template <typename Visit>
  void ForEachWithin(const Eigen::Vector3d& p, double radius, Visit visit) const {
    const Eigen::Vector3i c = Cell(p);
    const double r2 = radius * radius;
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (Eigen::Index j : it->second) {
            if ((points_.col(j) - p).squaredNorm() <= r2) visit(j);
          }
        }
      }
    }
  }

 private:
  [[nodiscard]] Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return {static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_)),
            static_cast<int>(std::floor(p.z() / cell_))};
  }
  static std::uint64_t Key(const Eigen::Vector3i& c) {
    return (static_cast<std::uint64_t>(c.x() & 0x1FFFFF)) | (static_cast<std::uint64_t>(c.y() & 0x1FFFFF) << 21) |
           (static_cast<std::uint64_t>(c.z() & 0x1FFFFF) << 42);
  }
  const Eigen::Matrix3Xd& points_;
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<Eigen::Index>> cells_;
};

// The seen face and how far inside it each of its points lies.
struct Face {
  Eigen::Matrix3Xd points;   // 3 x F
  Eigen::Matrix3Xd normals;  // 3 x F
  std::vector<double> inset;  // distance to the nearest border point [m]
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double radius = 0.0;  // [m] the neighbourhood of the border test
};

Face SeenFace(const SurfaceCloud& surface, const RunPointsOptions& options) {
  const SurfaceCloud usable = ValidatedSurface(surface, "run points: the fitted points", 20);
  const Eigen::Index n = usable.size();
  const Eigen::Vector3d mean = usable.normals.rowwise().sum().normalized();
  const double min_cos = std::cos(options.face_angle_deg * M_PI / 180.0);
  std::vector<bool> on_face(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) on_face[static_cast<std::size_t>(i)] = usable.normals.col(i).dot(mean) >= min_cos;
  const double radius = kNeighbourSpacings * EstimateScale(usable).spacing;
  const PointGrid grid(usable.points, radius);

  std::vector<Eigen::Index> face, border;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!on_face[static_cast<std::size_t>(i)]) continue;
    face.push_back(i);
    const Eigen::Vector3d p = usable.points.col(i), nrm = usable.normals.col(i);
    const Eigen::Vector3d t1 = nrm.unitOrthogonal(), t2 = nrm.cross(t1);
    bool beside_other = false;
    std::vector<double> angles;
    grid.ForEachWithin(p, radius, [&](Eigen::Index j) {
      if (j == i) return;
      if (!on_face[static_cast<std::size_t>(j)]) {
        beside_other = true;
        return;
      }
      const Eigen::Vector3d d = usable.points.col(j) - p;
      angles.push_back(std::atan2(d.dot(t2), d.dot(t1)));
    });
    bool is_border = beside_other || angles.size() < 3;
    if (!is_border) {
      std::sort(angles.begin(), angles.end());
      double gap = angles.front() + 2.0 * M_PI - angles.back();
      for (std::size_t k = 1; k < angles.size(); ++k) gap = std::max(gap, angles[k] - angles[k - 1]);
      is_border = gap > kMaxGapRad;
    }
    if (is_border) border.push_back(i);
  }
  if (face.empty()) throw InputError("run points: no fitted point faces the points' mean normal: no face to polish");

  Face out;
  out.points.resize(3, static_cast<Eigen::Index>(face.size()));
  out.normals.resize(3, static_cast<Eigen::Index>(face.size()));
  out.inset.assign(face.size(), std::numeric_limits<double>::infinity());
  for (std::size_t k = 0; k < face.size(); ++k) {
    out.points.col(static_cast<Eigen::Index>(k)) = usable.points.col(face[k]);
    out.normals.col(static_cast<Eigen::Index>(k)) = usable.normals.col(face[k]);
    for (Eigen::Index b : border) {
      out.inset[k] = std::min(out.inset[k], (usable.points.col(b) - usable.points.col(face[k])).norm());
    }
  }
  out.centroid = out.points.rowwise().mean();
  out.radius = radius;
  return out;
}

}  // namespace

nlohmann::json RunPointsOptions::ToJson() const {
  return {{"face_angle_deg", face_angle_deg},
          {"min_inset_m", min_inset_m},
          {"height_m", height_m},
          {"max_lateral_m", max_lateral_m},
          {"tool_radius_m", tool_radius_m}};
}

void RunPointsOptions::Validate() const {
  Check(face_angle_deg, "face_angle_deg", 0.0, true);
  if (face_angle_deg >= 90.0) {
    throw InputError(fmt::format("run points: face_angle_deg = {}; expected less than 90", face_angle_deg));
  }
  Check(min_inset_m, "min_inset_m", 0.0, false);
  Check(height_m, "height_m", 0.0, true);
  Check(max_lateral_m, "max_lateral_m", 0.0, false);
  Check(tool_radius_m, "tool_radius_m", 0.0, false);
}

Eigen::Matrix3Xd SeenFacePoints(const SurfaceCloud& surface, const RunPointsOptions& options) {
  options.Validate();
  return SeenFace(surface, options).points;
}

RunPoints ChooseTarget(const DistanceField& field, const SurfaceCloud& surface, const RunPointsOptions& options) {
  options.Validate();
  const Face face = SeenFace(surface, options);
  const double best = *std::max_element(face.inset.begin(), face.inset.end());
  if (!(best >= options.min_inset_m)) {
    throw InputError(fmt::format("run points: the seen face's most inside point is {:.1f} mm from its border; a default "
                                 "target needs {:.1f} mm (give the target with --to)",
                                 best * 1e3, options.min_inset_m * 1e3));
  }
  std::size_t pick = 0;
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < face.inset.size(); ++k) {
    if (face.inset[k] < std::max(best - kTie, options.min_inset_m)) continue;
    const double d = (face.points.col(static_cast<Eigen::Index>(k)) - face.centroid).norm();
    if (d < nearest) nearest = d, pick = k;
  }
  RunPoints points;
  points.target_inset_m = face.inset[pick];
  points.target = ProjectOntoLevelSet(field, face.points.col(static_cast<Eigen::Index>(pick)), options.tool_radius_m,
                                      30, 1e-4, "default target");
  if (field.Space(points.target) != FieldSpace::kTrusted) {
    throw InputError(fmt::format("run points: the default target {} is not in the field's trusted space (give --to)",
                                 internal::FormatPoint(points.target)));
  }
  return points;
}

void ChooseStart(const DistanceField& field, const SurfaceCloud& surface, const RunPointsOptions& options,
                 RunPoints& points) {
  options.Validate();
  const Face face = SeenFace(surface, options);
  // Candidates: face points inside by min_inset, within max_lateral of the target, farthest first.
  std::vector<std::size_t> order;
  std::vector<double> lateral(face.inset.size());
  for (std::size_t k = 0; k < face.inset.size(); ++k) {
    lateral[k] = (face.points.col(static_cast<Eigen::Index>(k)) - points.target).norm();
    if (face.inset[k] >= options.min_inset_m && lateral[k] <= options.max_lateral_m) order.push_back(k);
  }
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return lateral[a] > lateral[b]; });
  // The LMDS slides from the start's foot toward x* along the surface: the face must lie under
  // the whole way (not across a hole or a gap), so every point of the chord, each kChordStep,
  // has a face point within kChordReach.
  const PointGrid face_grid(face.points, std::max(face.radius, kChordReach));
  const auto over_face = [&](const Eigen::Vector3d& foot) {
    const Eigen::Vector3d chord = points.target - foot;
    const int steps = static_cast<int>(std::ceil(chord.norm() / kChordStep));
    for (int s = 1; s < steps; ++s) {
      bool near = false;
      face_grid.ForEachWithin(foot + chord * (static_cast<double>(s) / steps), kChordReach,
                              [&near](Eigen::Index) { near = true; });
      if (!near) return false;
    }
    return true;
  };
  for (std::size_t k : order) {
    const Eigen::Vector3d foot = face.points.col(static_cast<Eigen::Index>(k));
    if (!over_face(foot)) continue;
    if (const auto start = StartAbove(field, foot, options.height_m + options.tool_radius_m, options.tool_radius_m)) {
      points.start = *start;
      points.start_lateral_m = lateral[k];
      return;
    }
  }
  // The target is on the tool's level set already.
  if (const auto start = StartAbove(field, points.target, options.height_m, options.tool_radius_m)) {
    points.start = *start;
    points.start_lateral_m = 0.0;
    return;
  }
  throw InputError(fmt::format("run points: {:.0f} mm above the target {} is not in free space the capture saw "
                               "(give the start with --from)",
                               options.height_m * 1e3, internal::FormatPoint(points.target)));
}

std::optional<Eigen::Vector3d> NearestTrustedSurfacePoint(const DistanceField& field, const SurfaceCloud& surface,
                                                          const Eigen::Vector3d& x, const RunPointsOptions& options) {
  const Eigen::Matrix3Xd& p = surface.points;
  std::vector<std::pair<double, Eigen::Index>> by_distance;
  by_distance.reserve(static_cast<std::size_t>(p.cols()));
  for (Eigen::Index k = 0; k < p.cols(); ++k) {
    if (p.col(k).allFinite()) by_distance.emplace_back((p.col(k) - x).squaredNorm(), k);
  }
  constexpr std::size_t kTries = 256;
  const auto last = by_distance.begin() + static_cast<std::ptrdiff_t>(std::min(kTries, by_distance.size()));
  std::partial_sort(by_distance.begin(), last, by_distance.end());
  for (auto it = by_distance.begin(); it != last; ++it) {
    try {
      const Eigen::Vector3d q = ProjectOntoLevelSet(field, p.col(it->second), options.tool_radius_m, 30, 1e-4, "surface point");
      if (field.Space(q) == FieldSpace::kTrusted) return q;
    } catch (const InputError&) {
      // This point does not project within the trusted region: try the next one.
    }
  }
  return std::nullopt;
}

std::optional<Eigen::Vector3d> StartAbove(const DistanceField& field, const Eigen::Vector3d& foot, double lift,
                                          double tool_radius) {
  const FieldSample s = field.Evaluate(foot);
  if (s.status != FieldStatus::kOk) return std::nullopt;
  const Eigen::Vector3d start = foot + lift * s.normal;
  const FieldSample at = field.Evaluate(start);
  if (at.status != FieldStatus::kOk || at.space == FieldSpace::kUnknown || !(at.gamma > tool_radius)) {
    return std::nullopt;
  }
  return start;
}

}  // namespace glide
