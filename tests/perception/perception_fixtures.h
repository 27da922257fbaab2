#pragma once
// Hand-made perception fixtures: a box on a table seen by a pinhole depth camera
// (analytic ray casting, optional seeded noise), contacts on a known sphere.

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "io/capture.h"
#include "io/geometry.h"

namespace glide::test {

struct BoxOnTable {
  Eigen::Vector3d box_min{-0.06, -0.05, 0.0};  // [m] base frame, table at z = 0
  Eigen::Vector3d box_max{0.06, 0.05, 0.05};
  double table_half = 0.5;                     // table is a 1 m x 1 m square
};

// Camera 0.8 m above the table centre, tilted by `tilt` rad about base x, looking down.
inline Eigen::Isometry3d LookDown(double height, double tilt) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // Camera z (optical axis) = -base z; camera x = base x; camera y = -base y.
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  T.linear() = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()).toRotationMatrix() * R;
  T.translation() = Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()) * Eigen::Vector3d(0, 0, height);
  return T;
}

// Ray against an axis-aligned box (slab test); returns the entry distance or +inf.
inline double HitBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
                     const Eigen::Vector3d& hi) {
  double t0 = 0.0;
  double t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (o[a] < lo[a] || o[a] > hi[a]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double ta = (lo[a] - o[a]) / d[a];
    double tb = (hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1 ? t0 : std::numeric_limits<double>::infinity();
}

// Renders the scene into a Kinect-V2-sized depth frame (mm), noise sigma in metres.
inline Capture RenderBoxCapture(const BoxOnTable& scene, const Eigen::Isometry3d& T_base_camera, double noise_sigma,
                                unsigned seed, int width = 512, int height = 424) {
  Capture capture;
  capture.camera.width = width;
  capture.camera.height = height;
  capture.camera.fx = 366.0 * width / 512.0;
  capture.camera.fy = 366.0 * width / 512.0;
  capture.camera.cx = (width - 1) / 2.0;
  capture.camera.cy = (height - 1) / 2.0;
  capture.frames.resize(1);
  capture.frames[0].width = width;
  capture.frames[0].height = height;
  capture.frames[0].data.assign(static_cast<std::size_t>(width) * height, 0);
  capture.T_base_camera = T_base_camera;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_sigma);
  const Eigen::Vector3d o = T_base_camera.translation();
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const Eigen::Vector3d ray_c((u - capture.camera.cx) / capture.camera.fx, (v - capture.camera.cy) / capture.camera.fy,
                                  1.0);
      const Eigen::Vector3d d = T_base_camera.linear() * ray_c;
      double t = HitBox(o, d, scene.box_min, scene.box_max);
      if (!std::isfinite(t) && d.z() < 0.0) {
        const double tp = -o.z() / d.z();
        const Eigen::Vector3d p = o + tp * d;
        if (std::abs(p.x()) <= scene.table_half && std::abs(p.y()) <= scene.table_half) t = tp;
      }
      if (!std::isfinite(t)) continue;
      const double z = t + (noise_sigma > 0.0 ? noise(rng) : 0.0);  // ray_c has z = 1: t is the depth
      capture.frames[0].data[static_cast<std::size_t>(v) * width + u] = static_cast<std::uint16_t>(std::lround(z * 1000.0));
    }
  }
  return capture;
}

// The same scene as an organized cloud in the camera frame (what a PCD from a sensor holds).
inline SurfaceCloud ToOrganizedCameraCloud(const Capture& capture) {
  SurfaceCloud cloud;
  cloud.width = capture.frames[0].width;
  cloud.height = capture.frames[0].height;
  cloud.points.resize(3, static_cast<Eigen::Index>(capture.frames[0].data.size()));
  for (int v = 0; v < cloud.height; ++v) {
    for (int u = 0; u < cloud.width; ++u) {
      const auto i = static_cast<Eigen::Index>(v) * cloud.width + u;
      const double z = capture.frames[0].at(u, v) * capture.camera.depth_scale;
      if (z <= 0.0) {
        cloud.points.col(i).setConstant(std::numeric_limits<double>::quiet_NaN());
      } else {
        cloud.points.col(i) << (u - capture.camera.cx) / capture.camera.fx * z, (v - capture.camera.cy) / capture.camera.fy * z, z;
      }
    }
  }
  return cloud;
}

// Distance from p to the surface of an axis-aligned box.
inline double BoxSurfaceDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d outside = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  if (outside.norm() > 0.0) return outside.norm();
  return std::min((p - lo).minCoeff(), (hi - p).minCoeff());
}

}  // namespace glide::test
