#include "surface/observed_space.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <unordered_set>

#include <fmt/format.h>

#include "io/error.h"
#include "surface/mesh_scene.h"
#include "surface/training_set.h"

namespace glide {
namespace {

// Default voxel edge [m]: fine enough for a band of a centimetre, coarse enough for a domain
// of a few decimetres in a few megabytes.
constexpr double kMinVoxel = 0.002;
// Default lateral radius, in median point spacings: a point's band reaches past the gap to its
// neighbours, so a sampled surface is covered without holes.
constexpr double kLateralSpacings = 1.5;

void CheckPositive(double value, const char* name, bool zero_allowed) {
  if (!std::isfinite(value) || value < 0.0 || (!zero_allowed && value == 0.0)) {
    throw InputError(fmt::format("observed space: {} = {}; expected a finite value {} 0", name, value,
                                 zero_allowed ? ">=" : ">"));
  }
}

struct Grid {
  Eigen::Vector3d origin;
  double voxel = 0.0;
  Eigen::Vector3i dims;
  std::vector<std::uint8_t> labels;

  [[nodiscard]] Eigen::Vector3d Centre(int x, int y, int z) const {
    return origin + voxel * Eigen::Vector3d(x + 0.5, y + 0.5, z + 0.5);
  }
  [[nodiscard]] std::size_t Index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) +
           static_cast<std::size_t>(dims.x()) * (static_cast<std::size_t>(y) +
                                                 static_cast<std::size_t>(dims.y()) * static_cast<std::size_t>(z));
  }
  // Sets `bit` on every voxel of the box centre +/- half (clamped to the grid) whose centre
  // `inside` accepts.
  template <typename Inside>
  void Mark(const Eigen::Vector3d& centre, double half, std::uint8_t bit, Inside inside) {
    Eigen::Vector3i lo, hi;
    for (int c = 0; c < 3; ++c) {
      lo[c] = std::max(0, static_cast<int>(std::floor((centre[c] - half - origin[c]) / voxel)));
      hi[c] = std::min(dims[c] - 1, static_cast<int>(std::floor((centre[c] + half - origin[c]) / voxel)));
    }
    for (int z = lo.z(); z <= hi.z(); ++z) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int x = lo.x(); x <= hi.x(); ++x) {
          if (inside(Centre(x, y, z))) labels[Index(x, y, z)] |= bit;
        }
      }
    }
  }
  // Sets `bit` on every voxel whose centre lies within `radius` of p.
  void MarkBall(const Eigen::Vector3d& p, double radius, std::uint8_t bit) {
    const double r2 = radius * radius;
    Mark(p, radius, bit, [&](const Eigen::Vector3d& c) { return (c - p).squaredNorm() <= r2; });
  }
  // Sets `bit` on every voxel whose centre lies in the cylinder about p along n: t = d . n in
  // [t_lo, t_hi], radius `lateral` across.
  void MarkCylinder(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double t_lo, double t_hi, double lateral,
                    std::uint8_t bit) {
    const double half_length = 0.5 * (t_hi - t_lo);
    const double lateral2 = lateral * lateral;
    Mark(p + 0.5 * (t_lo + t_hi) * n, std::sqrt(half_length * half_length + lateral2), bit,
         [&](const Eigen::Vector3d& c) {
           const Eigen::Vector3d d = c - p;
           const double t = d.dot(n);
           return t >= t_lo && t <= t_hi && d.squaredNorm() - t * t <= lateral2;
         });
  }
};

// The axis-aligned bounds of the field's domain: its box and every gate.
Eigen::AlignedBox3d DomainBounds(const DistanceField& field) {
  Eigen::AlignedBox3d bounds;
  const auto add = [&bounds](const TrustedRegion& box) {
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d sign((corner & 1) ? 1.0 : -1.0, (corner & 2) ? 1.0 : -1.0, (corner & 4) ? 1.0 : -1.0);
      bounds.extend(Eigen::Vector3d(box.center + box.R_base_box * sign.cwiseProduct(box.half_extent)));
    }
  };
  add(field.trusted_region());
  for (const DistanceField& piece : field.gated_pieces()) add(piece.trusted_region());
  return bounds;
}

// Of a pixel's 3 x 3 neighbourhood at least this many must have a reading for it to free
// space: a scattered dropout is bridged by its neighbours, a region without readings (no
// return, beyond the silhouette) frees nothing.
constexpr int kMinReadings = 5;

// The depth map's readings as z [m] (along the optical axis), each the minimum of the
// readings in its 3 x 3 neighbourhood; NaN where fewer than kMinReadings of the nine have one.
std::vector<double> NearestReadings(const DepthMap& depth) {
  const int w = depth.width, h = depth.height;
  std::vector<double> out(static_cast<std::size_t>(w) * static_cast<std::size_t>(h),
                          std::numeric_limits<double>::quiet_NaN());
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      double nearest = std::numeric_limits<double>::infinity();
      int readings = 0;
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= w || vv >= h) continue;
          const double reading = depth.at(uu, vv);
          if (!(reading > 0.0)) continue;
          ++readings;
          nearest = std::min(nearest, reading);
        }
      }
      if (readings >= kMinReadings) {
        out[static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u)] = nearest;
      }
    }
  }
  return out;
}

void CarveAlongRays(Grid& grid, const DepthView& view, double margin) {
  const CameraIntrinsics& camera = view.camera.camera;
  if (view.depth.width != camera.width || view.depth.height != camera.height ||
      view.depth.z.size() != static_cast<std::size_t>(camera.width) * static_cast<std::size_t>(camera.height)) {
    throw InputError(fmt::format("observed space: depth frame {} x {} px but camera {} x {} px", view.depth.width,
                                 view.depth.height, camera.width, camera.height));
  }
  const std::vector<double> readings = NearestReadings(view.depth);
  const Eigen::Isometry3d T_camera_base = view.camera.T_base_camera.inverse();
  for (int z = 0; z < grid.dims.z(); ++z) {
    for (int y = 0; y < grid.dims.y(); ++y) {
      for (int x = 0; x < grid.dims.x(); ++x) {
        const Eigen::Vector3d p_camera = T_camera_base * grid.Centre(x, y, z);
        const Eigen::Vector2d uv = ProjectPoint(camera, p_camera);
        const double u = std::round(uv.x()), v = std::round(uv.y());
        if (!(u >= 0.0 && v >= 0.0 && u < camera.width && v < camera.height)) continue;
        const double reading = readings[static_cast<std::size_t>(v) * static_cast<std::size_t>(camera.width) +
                                        static_cast<std::size_t>(u)];
        if (p_camera.z() < reading - margin) grid.labels[grid.Index(x, y, z)] |= ObservedSpace::kFreeBit;
      }
    }
  }
}

// One point per cell of edge `cell`: enough to seed shells whose radius is about `cell`.
std::vector<Eigen::Index> OnePerCell(const SurfaceCloud& surface, const std::vector<Eigen::Index>& points,
                                     double cell) {
  std::unordered_set<std::uint64_t> seen;
  std::vector<Eigen::Index> out;
  for (Eigen::Index i : points) {
    const Eigen::Vector3d p = surface.points.col(i) / cell;
    const auto key = [](double c) { return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(c)) & 0x1FFFFF); };
    const std::uint64_t k = key(p.x()) | (key(p.y()) << 21) | (key(p.z()) << 42);
    if (seen.insert(k).second) out.push_back(i);
  }
  return out;
}

}  // namespace

void ObservedSpaceOptions::Validate() const {
  CheckPositive(band_m, "band_m", false);
  CheckPositive(lateral_m, "lateral_m", true);
  CheckPositive(voxel_m, "voxel_m", true);
  CheckPositive(free_margin_m, "free_margin_m", true);
  CheckPositive(noise_m, "noise_m", true);
  CheckPositive(shell_height_m, "shell_height_m", true);
  CheckPositive(shell_lateral_m, "shell_lateral_m", true);
  if (max_voxels < 1) throw InputError(fmt::format("observed space: max_voxels = {}; expected >= 1", max_voxels));
}

ObservedSpace::ObservedSpace(Eigen::Vector3d origin, double voxel_m, Eigen::Vector3i dims,
                             std::vector<std::uint8_t> labels, std::vector<ObservingCamera> cameras)
    : origin_(std::move(origin)),
      voxel_(voxel_m),
      inverse_voxel_(1.0 / voxel_m),
      dims_(dims),
      dims_d_(dims.cast<double>()),
      labels_(std::move(labels)),
      cameras_(std::move(cameras)) {
  if (!origin_.allFinite()) throw InputError("observed space: the grid's origin is not finite");
  if (!(std::isfinite(voxel_) && voxel_ > 0.0)) {
    throw InputError(fmt::format("observed space: voxel = {} m; expected a finite value > 0", voxel_));
  }
  if ((dims_.array() < 1).any()) {
    throw InputError(fmt::format("observed space: grid of {} x {} x {} voxels; expected at least 1 each way",
                                 dims_.x(), dims_.y(), dims_.z()));
  }
  const auto expected = static_cast<std::size_t>(dims_.x()) * static_cast<std::size_t>(dims_.y()) *
                        static_cast<std::size_t>(dims_.z());
  if (labels_.size() != expected) {
    throw InputError(fmt::format("observed space: {} labels for a grid of {} x {} x {} = {} voxels", labels_.size(),
                                 dims_.x(), dims_.y(), dims_.z(), expected));
  }
  for (std::uint8_t label : labels_) {
    if (label > (kTrustedBit | kFreeBit | kSurfaceBit)) {
      throw InputError(fmt::format("observed space: voxel label {}; expected 0 to 7", static_cast<int>(label)));
    }
  }
  for (const ObservingCamera& c : cameras_) ValidateCamera(c.camera, "observed space camera");
}

std::int64_t ObservedSpace::Count(FieldSpace space) const {
  std::int64_t count = 0;
  for (std::uint8_t label : labels_) {
    const FieldSpace s = (label & kTrustedBit) ? FieldSpace::kTrusted
                         : (label & kFreeBit)  ? FieldSpace::kFree
                                               : FieldSpace::kUnknown;
    count += s == space;
  }
  return count;
}

ObservedSpace BuildObservedSpace(const SurfaceCloud& surface, const DistanceField& field,
                                 const ObservedSpaceOptions& options, const std::vector<DepthView>& views) {
  options.Validate();
  if (!surface.has_normals()) throw InputError("observed space: the surface points have no normals");
  std::vector<Eigen::Index> points;
  for (Eigen::Index i = 0; i < surface.size(); ++i) {
    if (surface.points.col(i).allFinite() && surface.normals.col(i).allFinite() &&
        surface.normals.col(i).norm() > 0.5) {
      points.push_back(i);
    }
  }
  if (points.empty()) throw InputError("observed space: no finite surface point with a normal");

  const Eigen::AlignedBox3d bounds = DomainBounds(field);
  Grid grid;
  const double volume = bounds.sizes().prod();
  grid.voxel = options.voxel_m > 0.0
                   ? options.voxel_m
                   : std::max(kMinVoxel, std::cbrt(volume / static_cast<double>(options.max_voxels)));
  grid.origin = bounds.min();
  const auto size_grid = [&] {
    for (int c = 0; c < 3; ++c) grid.dims[c] = std::max(1, static_cast<int>(std::ceil(bounds.sizes()[c] / grid.voxel)));
    return grid.dims.cast<double>().prod();
  };
  double voxels = size_grid();
  // The default voxel: grown by 1 % steps while whole voxels round the grid past the bound.
  while (options.voxel_m == 0.0 && voxels > static_cast<double>(options.max_voxels)) {
    grid.voxel *= 1.01;
    voxels = size_grid();
  }
  if (voxels > static_cast<double>(options.max_voxels)) {
    throw InputError(fmt::format("observed space: a voxel of {} m gives {:.0f} voxels over the field's domain; expected "
                                 "at most max_voxels = {} (use a larger voxel)",
                                 grid.voxel, voxels, options.max_voxels));
  }
  grid.labels.assign(static_cast<std::size_t>(voxels), 0);

  double lateral = options.lateral_m;
  if (lateral == 0.0) {
    SurfaceCloud finite;
    finite.points.resize(3, static_cast<Eigen::Index>(points.size()));
    finite.normals.resize(3, static_cast<Eigen::Index>(points.size()));
    for (std::size_t j = 0; j < points.size(); ++j) {
      finite.points.col(static_cast<Eigen::Index>(j)) = surface.points.col(points[j]);
      finite.normals.col(static_cast<Eigen::Index>(j)) = surface.normals.col(points[j]).normalized();
    }
    lateral = kLateralSpacings * EstimateScale(finite).spacing;
  }
  lateral = std::max(lateral, grid.voxel);

  // Without a camera the points are taught strokes, a centimetre or so apart: the band reaches
  // across the gaps between them (the field interpolates there over a few millimetres), while
  // the seen surface stays within the points' own spacing.
  const double band_lateral = !views.empty() ? lateral : std::max(lateral, options.shell_lateral_m);
  for (Eigen::Index i : points) {
    const Eigen::Vector3d n = surface.normals.col(i).normalized();
    grid.MarkCylinder(surface.points.col(i), n, -options.band_m, options.band_m, band_lateral,
                      ObservedSpace::kTrustedBit);
    // The seen surface: the ball of the lateral radius (at most the band), inside the cylinder.
    grid.MarkBall(surface.points.col(i), std::min(lateral, options.band_m), ObservedSpace::kSurfaceBit);
  }
  std::vector<ObservingCamera> cameras;
  if (!views.empty()) {
    const double margin =
        options.free_margin_m > 0.0 ? options.free_margin_m : 2.0 * grid.voxel + 3.0 * options.noise_m;
    for (const DepthView& view : views) {
      CarveAlongRays(grid, view, margin);
      cameras.push_back(view.camera);
    }
  } else if (options.shell_height_m > 0.0) {
    // The tool came down over the whole taught region, between its strokes too.
    for (Eigen::Index i : OnePerCell(surface, points, lateral)) {
      grid.MarkCylinder(surface.points.col(i), surface.normals.col(i).normalized(), 0.0, options.shell_height_m,
                        band_lateral, ObservedSpace::kFreeBit);
    }
  }
  return ObservedSpace(grid.origin, grid.voxel, grid.dims, std::move(grid.labels), std::move(cameras));
}

ObservedSpace BuildObservedSpace(const SurfaceCloud& surface, const DistanceField& field,
                                 const ObservedSpaceOptions& options, const DepthView* view) {
  std::vector<DepthView> views;
  if (view != nullptr) views.push_back(*view);
  return BuildObservedSpace(surface, field, options, views);
}

void AttachObservedSpace(DistanceField& field, const SurfaceCloud& surface, double noise_m,
                         const std::vector<DepthView>& views, ObservedSpaceOptions options) {
  options.noise_m = noise_m;
  field.SetObservedSpace(std::make_shared<const ObservedSpace>(BuildObservedSpace(surface, field, options, views)));
}

void AttachObservedSpace(DistanceField& field, const SurfaceCloud& surface, double noise_m,
                         const Capture* depth_capture, const DepthMap* fused, ObservedSpaceOptions options) {
  std::optional<DepthMap> single;
  std::vector<DepthView> views;
  if (depth_capture != nullptr) {
    if (!depth_capture->views.empty()) {
      throw InputError(fmt::format("observed space: capture {} has {} views: give each view's depth and refined pose",
                                   depth_capture->folder.string(), depth_capture->views.size()));
    }
    if (fused == nullptr) {
      if (depth_capture->frames.size() != 1) {
        throw InputError(fmt::format("observed space: capture {} has {} depth frames but no fused depth map was given",
                                     depth_capture->folder.string(), depth_capture->frames.size()));
      }
      single = ToDepthMap(depth_capture->frames.front(), depth_capture->camera);
      fused = &*single;
    }
    views.push_back(DepthView{*fused, ObservingCamera{depth_capture->camera, depth_capture->T_base_camera.value_or(
                                                                                 Eigen::Isometry3d::Identity())}});
  }
  AttachObservedSpace(field, surface, noise_m, views, std::move(options));
}

std::vector<bool> VisibleFromCameras(const std::vector<ObservingCamera>& cameras, const MeshScene& mesh,
                                     const Eigen::Matrix3Xd& points, double tolerance_m) {
  std::vector<bool> visible(static_cast<std::size_t>(points.cols()), false);
  for (const ObservingCamera& camera : cameras) {
    const std::vector<bool> seen = VisibleFromCamera(camera, mesh, points, tolerance_m);
    for (std::size_t i = 0; i < visible.size(); ++i) visible[i] = visible[i] || seen[i];
  }
  return visible;
}

std::vector<bool> VisibleFromCamera(const ObservingCamera& camera, const MeshScene& mesh, const Eigen::Matrix3Xd& points,
                                    double tolerance_m) {
  std::vector<bool> visible(static_cast<std::size_t>(points.cols()), false);
  const Eigen::Vector3d centre = camera.T_base_camera.translation();
  const Eigen::Isometry3d T_camera_base = camera.T_base_camera.inverse();
  const CameraIntrinsics& intrinsics = camera.camera;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = points.col(i);
    const Eigen::Vector2d uv = ProjectPoint(intrinsics, T_camera_base * p);
    if (!(uv.x() >= -0.5 && uv.y() >= -0.5 && uv.x() < intrinsics.width - 0.5 && uv.y() < intrinsics.height - 0.5)) {
      continue;
    }
    const Eigen::Vector3d to = p - centre;
    const double range = to.norm();
    if (!(range > tolerance_m)) continue;
    visible[static_cast<std::size_t>(i)] = !mesh.Occluded(centre, to / range, 0.0, range - tolerance_m);
  }
  return visible;
}

}  // namespace glide
