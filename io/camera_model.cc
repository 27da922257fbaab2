// Pinhole camera with OpenCV's 5-coefficient distortion model: pixel rays, depth
// back-projection and projection (docs/formats.md, camera.json).

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <limits>

#include "io/capture.h"
#include "io/error.h"
#include "io/undistort_internal.h"

namespace glide {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool HasDistortion(const CameraIntrinsics& camera) {
  if (!camera.distortion) return false;
  for (double k : *camera.distortion) {
    if (k != 0.0) return true;
  }
  return false;
}

bool SameCamera(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy &&
         a.distortion == b.distortion;
}

}  // namespace

void ValidateDepthAgainstCamera(const DepthImage& depth, const CameraIntrinsics& camera,
                                const std::filesystem::path& what) {
  if (depth.width != camera.width || depth.height != camera.height) {
    throw InputError(fmt::format("{}: depth image is {}x{} but camera.json says {}x{}", what.string(), depth.width,
                                 depth.height, camera.width, camera.height));
  }
  if (depth.data.size() != static_cast<std::size_t>(depth.width) * static_cast<std::size_t>(depth.height)) {
    throw InputError(fmt::format("{}: depth image holds {} pixels, expected {}x{}", what.string(), depth.data.size(),
                                 depth.width, depth.height));
  }
}

Eigen::Vector3d PixelRay(const CameraIntrinsics& camera, double u, double v) {
  ValidateCamera(camera, "PixelRay camera");
  if (!HasDistortion(camera)) return {(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0};
  // The same inverse as PixelRays, so a pixel's ray is the same either way.
  const Eigen::Matrix2Xd n = internal::UndistortPixelGrid(camera, u, v, 1, 1);
  return {n(0, 0), n(1, 0), 1.0};
}

Eigen::Matrix2Xd PixelRays(const CameraIntrinsics& camera) {
  ValidateCamera(camera, "PixelRays camera");
  if (HasDistortion(camera)) {
    Eigen::Index unresolved = 0;
    Eigen::Matrix2Xd rays = internal::UndistortPixelGrid(camera, 0.0, 0.0, camera.width, camera.height, &unresolved);
    if (unresolved > 0) {
      spdlog::warn("camera: {} of {} pixels have no undistorted ray (the distortion model folds back before them); "
                   "they read as no depth",
                   unresolved, rays.cols());
    }
    return rays;
  }
  const Eigen::Index n = static_cast<Eigen::Index>(camera.width) * camera.height;
  Eigen::Matrix2Xd pixels(2, n);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) pixels.col(static_cast<Eigen::Index>(v) * camera.width + u) << u, v;
  }
  pixels.row(0) = (pixels.row(0).array() - camera.cx) / camera.fx;
  pixels.row(1) = (pixels.row(1).array() - camera.cy) / camera.fy;
  return pixels;
}

namespace {

// Calls point(i, x, y, z) for every pixel i of n: z = z_of(i) along the optical axis and
// (x, y) = z * ray, or all NaN where there is no point (z not > 0, or no ray). Returns the
// number of points.
template <class Depth, class Point>
long long BackProject(Eigen::Index n, Depth&& z_of, const Eigen::Matrix2Xd& rays, Point&& point) {
  if (rays.cols() != n) {
    throw InputError(
        fmt::format("BackProjectDepth: {} rays for {} pixels (rays must be PixelRays(camera))", rays.cols(), n));
  }
  long long valid = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double z = z_of(i);
    // A pixel without an undistorted ray (NaN, see PixelRays) reads as no depth.
    if (!(z > 0.0) || std::isnan(rays(0, i))) {
      point(i, kNaN, kNaN, kNaN);
      continue;
    }
    point(i, rays(0, i) * z, rays(1, i) * z, z);
    ++valid;
  }
  return valid;
}

// z [m] of a depth image's pixel i: d * depth_scale + depth_offset_m, NaN where d = 0.
auto DepthOf(const DepthImage& depth, const CameraIntrinsics& camera) {
  return [&depth, scale = camera.depth_scale, offset = camera.depth_offset_m](Eigen::Index i) {
    const std::uint16_t d = depth.data[static_cast<std::size_t>(i)];
    return d == 0 ? kNaN : d * scale + offset;
  };
}

template <class Point>
long long BackProject(const DepthImage& depth, const CameraIntrinsics& camera, const Eigen::Matrix2Xd& rays,
                      Point&& point) {
  ValidateDepthAgainstCamera(depth, camera, "BackProjectDepth");
  return BackProject(static_cast<Eigen::Index>(depth.data.size()), DepthOf(depth, camera), rays, point);
}

// One cached ray table per thread: undistorting every pixel costs far more than the
// back-projection itself, and a stream of frames shares one camera.
const Eigen::Matrix2Xd& CachedRays(const CameraIntrinsics& camera) {
  struct RayCache {
    CameraIntrinsics camera;
    Eigen::Matrix2Xd rays;
  };
  thread_local RayCache cache;
  if (cache.rays.cols() == 0 || !SameCamera(cache.camera, camera)) {
    cache.rays = PixelRays(camera);
    cache.camera = camera;
  }
  return cache.rays;
}

}  // namespace

Eigen::Matrix3Xd BackProjectDepth(const DepthImage& depth, const CameraIntrinsics& camera,
                                  const Eigen::Matrix2Xd& rays) {
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(depth.data.size()));
  BackProject(depth, camera, rays, [&](Eigen::Index i, double x, double y, double z) { points.col(i) << x, y, z; });
  return points;
}

Eigen::Matrix3Xd BackProjectDepth(const DepthImage& depth, const CameraIntrinsics& camera) {
  ValidateDepthAgainstCamera(depth, camera, "BackProjectDepth");
  return BackProjectDepth(depth, camera, CachedRays(camera));
}

namespace {

// Writes pixel i's point as floats at xyz[i * stride + 0, 1, 2].
auto FloatWriter(float* xyz, std::size_t stride) {
  return [xyz, stride](Eigen::Index i, double x, double y, double z) {
    float* p = xyz + static_cast<std::size_t>(i) * stride;
    p[0] = static_cast<float>(x);
    p[1] = static_cast<float>(y);
    p[2] = static_cast<float>(z);
  };
}

}  // namespace

long long BackProjectDepthInto(const DepthImage& depth, const CameraIntrinsics& camera, float* xyz,
                               std::size_t stride) {
  ValidateDepthAgainstCamera(depth, camera, "BackProjectDepth");
  return BackProject(depth, camera, CachedRays(camera), FloatWriter(xyz, stride));
}

long long BackProjectDepthInto(const DepthMap& depth, const CameraIntrinsics& camera, float* xyz, std::size_t stride) {
  const std::size_t n = static_cast<std::size_t>(camera.width) * static_cast<std::size_t>(camera.height);
  if (depth.width != camera.width || depth.height != camera.height || depth.z.size() != n) {
    throw InputError(fmt::format("BackProjectDepth: depth map is {}x{} ({} values) but the camera is {}x{}",
                                 depth.width, depth.height, depth.z.size(), camera.width, camera.height));
  }
  return BackProject(
      static_cast<Eigen::Index>(n), [&](Eigen::Index i) { return depth.z[static_cast<std::size_t>(i)]; },
      CachedRays(camera), FloatWriter(xyz, stride));
}

DepthMap ToDepthMap(const DepthImage& depth, const CameraIntrinsics& camera) {
  ValidateDepthAgainstCamera(depth, camera, "depth map");
  DepthMap map;
  map.width = depth.width;
  map.height = depth.height;
  map.z.resize(depth.data.size());
  const auto z_of = DepthOf(depth, camera);
  for (std::size_t i = 0; i < map.z.size(); ++i) map.z[i] = z_of(static_cast<Eigen::Index>(i));
  return map;
}

Eigen::Vector2d ProjectPoint(const CameraIntrinsics& camera, const Eigen::Vector3d& p_camera) {
  if (!(p_camera.z() > 0.0)) return {kNaN, kNaN};
  const double x = p_camera.x() / p_camera.z();
  const double y = p_camera.y() / p_camera.z();
  double xd = x, yd = y;
  if (HasDistortion(camera)) {
    // OpenCV's distortion model (k1, k2, p1, p2, k3), as cv::projectPoints applies it; five
    // lines by hand beat a cv::Mat round trip per point.
    const auto& [k1, k2, p1, p2, k3] = *camera.distortion;
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
  }
  return {camera.fx * xd + camera.cx, camera.fy * yd + camera.cy};
}

}  // namespace glide
