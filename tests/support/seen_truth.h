#pragma once
// A fitted field against the truth over the surface a depth capture saw, computed with none
// of glide's report code: area-uniform samples of the truth, kept where the camera's ray
// reaches them first, the capture's first depth frame has a reading there within 5 mm of
// them, the view is at most 75 deg oblique, they are at least 1 cm above the table (the band
// perception removes with it) and a perceived point lies within 5 mm (perception kept that
// part); Gamma at p + t n, t uniform in [-band, band], against the shape's signed distance,
// and grad Gamma against its normal where the surface is smooth (the normal 4 mm away in
// eight tangent directions, found by projecting onto the surface along the distance's
// gradient, within 15 deg of the sample's).

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "io/capture.h"
#include "io/geometry.h"
#include "surface/distance_field.h"
#include "surface/mesh_scene.h"
#include "tests/support/analytic_shapes.h"

namespace glide::test {

struct SeenTruthFigures {
  double band_rms_m = 0.0;   // Gamma - sd over the band
  double band_mean_m = 0.0;  // its mean: > 0 where the zero set lies inside the truth
  double normal_p95_deg = 0.0;
  std::size_t samples = 0;
};

inline double Percentile95(std::vector<double> v) {
  const auto rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(v.size()))) - 1;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(rank), v.end());
  return v[rank];
}

// Whether the surface is smooth at p (normal n): see the file comment.
inline bool SmoothAt(const SignedDistance& sd, const Normal& normal, const Eigen::Vector3d& p,
                     const Eigen::Vector3d& n) {
  const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  for (int k = 0; k < 8; ++k) {
    const double a = k * M_PI / 4.0;
    Eigen::Vector3d q = p + 0.004 * (std::cos(a) * t1 + std::sin(a) * t2);
    for (int step = 0; step < 3; ++step) q -= sd(q) * normal(q);
    if (normal(q).dot(n) < std::cos(15.0 * M_PI / 180.0)) return false;
  }
  return true;
}

// The figures of the file comment. `capture` holds the truth; `sd` and `normal` are in its
// base frame; `band_m` the half width of the band.
inline SeenTruthFigures MeasureSeenTruth(const Capture& capture, const DistanceField& field, const SurfaceCloud& cloud,
                                         const SignedDistance& sd, const Normal& normal, std::uint64_t seed,
                                         double band_m) {
  const TriangleMesh& truth = *capture.truth;
  const MeshScene scene(truth, "truth");
  const Eigen::Isometry3d T_base_camera = capture.T_base_camera.value_or(Eigen::Isometry3d::Identity());
  const Eigen::Isometry3d T_camera_base = T_base_camera.inverse();
  const Eigen::Vector3d centre = T_base_camera.translation();
  const DepthImage& depth = capture.frames.front();
  std::vector<double> areas;
  for (Eigen::Index f = 0; f < truth.triangles.cols(); ++f) {
    const auto t = truth.triangles.col(f);
    areas.push_back(0.5 * (truth.vertices.col(t(1)) - truth.vertices.col(t(0)))
                              .cross(truth.vertices.col(t(2)) - truth.vertices.col(t(0)))
                              .norm());
  }
  std::mt19937_64 rng(seed);
  std::discrete_distribution<Eigen::Index> pick(areas.begin(), areas.end());
  std::uniform_real_distribution<double> unit(0.0, 1.0), offset(-band_m, band_m);
  std::vector<double> band, angles;
  SeenTruthFigures out;
  for (int k = 0; k < 20000; ++k) {
    const auto t = truth.triangles.col(pick(rng));
    const double r1 = std::sqrt(unit(rng)), r2 = unit(rng);
    const Eigen::Vector3d p = (1.0 - r1) * truth.vertices.col(t(0)) + r1 * (1.0 - r2) * truth.vertices.col(t(1)) +
                              r1 * r2 * truth.vertices.col(t(2));
    if (p.z() < 0.01) continue;  // the table band
    const Eigen::Vector3d n = normal(p);
    const Eigen::Vector3d to = p - centre;
    const double range = to.norm();
    if (n.dot(-to / range) < std::cos(75.0 * M_PI / 180.0)) continue;  // oblique or facing away
    if (scene.Occluded(centre, to / range, 0.0, range - 0.002)) continue;
    const Eigen::Vector3d p_camera = T_camera_base * p;
    const Eigen::Vector2d uv = ProjectPoint(capture.camera, p_camera);
    const long u = std::lround(uv.x()), v = std::lround(uv.y());
    if (u < 0 || v < 0 || u >= depth.width || v >= depth.height) continue;
    const int reading = depth.at(static_cast<int>(u), static_cast<int>(v));
    if (reading == 0 ||
        std::abs(reading * capture.camera.depth_scale + capture.camera.depth_offset_m - p_camera.z()) > 0.005) {
      continue;
    }
    if ((cloud.points.colwise() - p).colwise().squaredNorm().minCoeff() > 0.005 * 0.005) continue;
    ++out.samples;
    const Eigen::Vector3d q = p + offset(rng) * n;
    band.push_back(field.Gamma(q) - sd(q));
    if (SmoothAt(sd, normal, p, n)) {
      angles.push_back(std::acos(std::clamp(field.Evaluate(p).normal.dot(n), -1.0, 1.0)) * 180.0 / M_PI);
    }
  }
  double sum = 0.0, sum2 = 0.0;
  for (double e : band) {
    sum += e;
    sum2 += e * e;
  }
  const auto n = static_cast<double>(band.size());
  out.band_rms_m = band.empty() ? NAN : std::sqrt(sum2 / n);
  out.band_mean_m = band.empty() ? NAN : sum / n;
  out.normal_p95_deg = angles.empty() ? NAN : Percentile95(angles);
  return out;
}

// The shape as placed in the base frame: its signed distance and its outward normal.
struct PlacedShape {
  SignedDistance sd;
  Normal normal;
};

// An analytic shape moved by synth's translation of its mesh.
inline PlacedShape Translated(const SignedDistance& sd, const Eigen::Vector3d& shift) {
  const SignedDistance moved = [sd, shift](const Eigen::Vector3d& p) { return sd(p - shift); };
  return PlacedShape{moved, [moved](const Eigen::Vector3d& p) { return GradientOf(moved, p); }};
}

// A mesh with no analytic shape (a scan): its own signed distance (Embree, pseudo-normals)
// and its normal interpolated from area-weighted vertex normals at the closest point (a
// scan's face normals are rough; the interpolated normal is the surface's).
inline PlacedShape MeshShape(const TriangleMesh& placed) {
  auto scene = std::make_shared<MeshScene>(placed, "placed mesh");
  auto vertex_normals = std::make_shared<Eigen::Matrix3Xd>(Eigen::Matrix3Xd::Zero(3, placed.vertices.cols()));
  for (Eigen::Index f = 0; f < placed.triangles.cols(); ++f) {
    const auto t = placed.triangles.col(f);
    const Eigen::Vector3d n =
        (placed.vertices.col(t(1)) - placed.vertices.col(t(0))).cross(placed.vertices.col(t(2)) - placed.vertices.col(t(0)));
    for (int c = 0; c < 3; ++c) vertex_normals->col(t(c)) += n;
  }
  vertex_normals->colwise().normalize();
  const SignedDistance sd = [scene](const Eigen::Vector3d& p) { return scene->SignedDistance(p); };
  const Normal normal = [scene, vertex_normals](const Eigen::Vector3d& p) {
    const ClosestPoint cp = scene->Closest(p);
    const TriangleMesh& m = scene->mesh();
    const auto t = m.triangles.col(cp.triangle);
    const Eigen::Vector3d a = m.vertices.col(t(0)), b = m.vertices.col(t(1)), c = m.vertices.col(t(2));
    // Barycentric coordinates of the closest point.
    const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = cp.point - a;
    const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1), d20 = v2.dot(v0), d21 = v2.dot(v1);
    const double den = d00 * d11 - d01 * d01;
    const double wb = (d11 * d20 - d01 * d21) / den, wc = (d00 * d21 - d01 * d20) / den;
    return Eigen::Vector3d(((1.0 - wb - wc) * vertex_normals->col(t(0)) + wb * vertex_normals->col(t(1)) +
                            wc * vertex_normals->col(t(2)))
                               .normalized());
  };
  return PlacedShape{sd, normal};
}

}  // namespace glide::test
