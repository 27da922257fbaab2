// PerceiveViews: a multi-view capture's views perceived one by one, each registered onto the
// ones before it from its recorded extrinsics, then merged per voxel (docs/perception.md,
// "Multi-view captures").

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <nlohmann/json.hpp>

#include <Eigen/Eigenvalues>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "io/error.h"
#include "perception/multi_view_internal.h"
#include "perception/perception.h"
#include "perception/stage_log_internal.h"

namespace glide {
namespace {

using CloudPN = pcl::PointCloud<pcl::PointNormal>;

constexpr double kDeg = std::numbers::pi / 180.0;
// Fewer correspondences than this on the overlap: too little to register on.
constexpr long long kMinOverlap = 50;
// Gauss-Newton stops after this many iterations or when a step moves the overlap by less than
// a micrometre (millimetre errors converge within 10 or so).
constexpr int kIterations = 50;
constexpr double kConvergedStep = 1e-6;  // [m]
// A direction of motion is pinned when the overlap holds at least this share of the
// information of the best-pinned direction (its standard deviation at most 10 times the best
// one's): independent of how far off the recorded pose is, and of the noise. A box corner
// pins all six directions, a plane three, a dome's face about three (on the mirror's face the
// free directions hold 0.2-0.6 % of the best's information, the pinned ones 27-100 %).
constexpr double kMinInformationShare = 0.01;
// Merge: within a voxel, normals more than this far apart are two sides of the part (a thin
// wall seen from both views), not two views of one side.
constexpr double kSameSideDeg = 30.0;
// Incidence cosine floor of a view's weight (grazing points weigh little, never nothing).
constexpr double kMinCosine = 0.05;

// The cloud as PCL points (floats), moved by -centre: near the origin floats keep sub-micron steps.
CloudPN ToPcl(const SurfaceCloud& cloud, const Eigen::Vector3d& centre) {
  CloudPN out;
  out.reserve(static_cast<std::size_t>(cloud.size()));
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    pcl::PointNormal q;
    q.getVector3fMap() = (cloud.points.col(i) - centre).cast<float>();
    q.getNormalVector3fMap() = cloud.normals.col(i).normalized().cast<float>();
    q.curvature = 0.0F;
    out.push_back(q);
  }
  return out;
}

SurfaceCloud Transformed(const SurfaceCloud& cloud, const Eigen::Isometry3d& T) {
  SurfaceCloud out = cloud;
  out.points = T * cloud.points;
  out.normals = T.linear() * cloud.normals;
  return out;
}

struct Overlap {
  long long count = 0;
  double rms_m = 0.0;
  // The point-to-plane problem's information about a small rigid motion (w, t) of the source:
  // the residual of pair i changes by n_i . (w x p_i + t) = [p_i x n_i; n_i] . (w, t). A is
  // the sum of J_i J_i^T with the rotation part scaled by the overlap's RMS radius L (so both
  // parts are metres); sqrt(rms^2 / lambda) along an eigenvector is how well the overlap pins
  // the motion that way down (the standard deviation of the estimate).
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> gradient = Eigen::Matrix<double, 6, 1>::Zero();  // sum of J_i r_i
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // of the overlap's source points: the rotation's centre
  double radius_m = 0.0;
};

// Point-to-plane distances of `source` to its nearest point of `target` within max_m.
Overlap MeasureOverlap(const CloudPN& source, const CloudPN::ConstPtr& target, const pcl::KdTreeFLANN<pcl::PointNormal>& tree,
                       double max_m) {
  Overlap o;
  double sum2 = 0.0;
  std::vector<int> index(1);
  std::vector<float> d2(1);
  struct Pair {
    Eigen::Vector3d p, n;
    double r;
  };
  std::vector<Pair> pairs;  // source point, target normal, residual
  for (const pcl::PointNormal& p : source) {
    if (tree.nearestKSearch(p, 1, index, d2) != 1 || d2[0] > max_m * max_m) continue;
    const pcl::PointNormal& q = (*target)[static_cast<std::size_t>(index[0])];
    const Eigen::Vector3d n = q.getNormalVector3fMap().cast<double>();
    if (n.dot(p.getNormalVector3fMap().cast<double>()) < std::cos(kSameSideDeg * kDeg)) continue;
    const double d = n.dot((p.getVector3fMap() - q.getVector3fMap()).cast<double>());
    sum2 += d * d;
    ++o.count;
    pairs.push_back({p.getVector3fMap().cast<double>(), n, d});
  }
  o.rms_m = o.count > 0 ? std::sqrt(sum2 / static_cast<double>(o.count)) : 0.0;
  if (pairs.empty()) return o;
  for (const Pair& q : pairs) o.centre += q.p;
  o.centre /= static_cast<double>(pairs.size());
  double r2 = 0.0;
  for (const Pair& q : pairs) r2 += (q.p - o.centre).squaredNorm();
  o.radius_m = std::max(std::sqrt(r2 / static_cast<double>(pairs.size())), 1e-3);
  for (const Pair& q : pairs) {
    Eigen::Matrix<double, 6, 1> J;
    J << (q.p - o.centre).cross(q.n) / o.radius_m, q.n;
    o.information += J * J.transpose();
    o.gradient += J * q.r;
  }
  return o;
}

}  // namespace

namespace internal {

// Registers `view`'s cloud (base frame, recorded pose) onto `target` (the views before it):
// point-to-plane Gauss-Newton from the recorded pose (correspondences: each source point's
// nearest target point within registration_max_distance whose normal agrees within 30 deg),
// restricted to the motions the overlap pins down. A smooth part seen from two sides lets
// one view slide along the other (a dome's face: along the face and about its normal); there
// the optimum follows the views' small systematic differences rather than the truth (on the
// mirror, 5 mm and 1 deg from the true pose with the views 0.25 mm apart), so along each
// eigen-direction of the information holding less than kMinInformationShare of the best
// direction's the recorded pose is kept (degeneracy-aware ICP, after Zhang, Kaess and Singh,
// ICRA 2016). Fills the view's correction and figures, or its note when refused.
void RegisterView(const SurfaceCloud& source_cloud, const SurfaceCloud& target_cloud, const PerceptionOptions& options,
                  PerceivedView& view) {
  const Eigen::Vector3d centre = target_cloud.points.rowwise().mean();
  const CloudPN::Ptr target(new CloudPN(ToPcl(target_cloud, centre)));
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud(target);
  Eigen::Isometry3d correction = Eigen::Isometry3d::Identity();  // base frame
  auto overlap_at = [&](const Eigen::Isometry3d& C) {
    return MeasureOverlap(ToPcl(Transformed(source_cloud, C), centre), target, tree, options.registration_max_distance);
  };
  const Overlap before = overlap_at(correction);
  view.overlap = before.count;
  view.overlap_rms_before_m = view.overlap_rms_after_m = before.rms_m;
  if (before.count < kMinOverlap) {
    view.note = fmt::format("{} points overlap the views before it (at least {} needed)", before.count, kMinOverlap);
    return;
  }
  int pinned = 0;
  for (int iteration = 0; iteration < kIterations; ++iteration) {
    const Overlap o = overlap_at(correction);
    if (o.count < kMinOverlap) break;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(o.information);
    Eigen::Matrix<double, 6, 1> step = Eigen::Matrix<double, 6, 1>::Zero();
    pinned = 0;
    const double best = eig.eigenvalues()(5);  // ascending
    for (int k = 0; k < 6; ++k) {
      const double lambda = eig.eigenvalues()(k);
      if (!(lambda > 0.0) || lambda < kMinInformationShare * best) continue;
      step -= eig.eigenvectors().col(k) * (eig.eigenvectors().col(k).dot(o.gradient) / lambda);
      ++pinned;
    }
    // The step (w L, t) about the overlap's centre, in the centred frame, to the base frame.
    const Eigen::Vector3d w = step.head<3>() / o.radius_m, t = step.tail<3>();
    Eigen::Isometry3d delta = Eigen::Isometry3d::Identity();
    if (w.norm() > 0.0) delta.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    const Eigen::Vector3d c = o.centre + centre;
    delta.translation() = c + t - delta.linear() * c;
    correction = delta * correction;
    if (t.norm() + w.norm() * o.radius_m < kConvergedStep) break;
  }
  const Eigen::Matrix3Xd moved = correction * source_cloud.points;
  const double shift = std::sqrt((moved - source_cloud.points).colwise().squaredNorm().mean());
  const double angle = Eigen::AngleAxisd(correction.linear()).angle() / kDeg;
  if (shift > options.registration_max_correction || angle > options.registration_max_rotation_deg) {
    view.note = fmt::format("the correction moves the view by {:.2f} mm and turns it by {:.3f} deg (at most {:.1f} mm "
                            "and {:.1f} deg: check its extrinsics.json)",
                            shift * 1e3, angle, options.registration_max_correction * 1e3,
                            options.registration_max_rotation_deg);
    return;
  }
  const Overlap after = overlap_at(correction);
  view.correction = correction;
  view.correction_m = shift;
  view.correction_deg = angle;
  view.pinned_directions = pinned;
  view.overlap = after.count;
  view.overlap_rms_after_m = after.rms_m;
  view.refined = true;
}

}  // namespace internal

namespace {

// Merge per voxel: within a voxel, the points of one side (normals within kSameSideDeg of the
// side's first point) become one, the weighted mean of positions and normals, weights
// w = frames cos^2(incidence) / range^4 (a time-of-flight reading's variance grows with the
// range squared and falls with the incidence cosine, and the mean of N frames has 1/N of it).
struct Side {
  Eigen::Vector3d first_normal, sum_p = Eigen::Vector3d::Zero(), sum_n = Eigen::Vector3d::Zero();
  double sum_w = 0.0, sum_reliable = 0.0;
};

SurfaceCloud Merge(const std::vector<SurfaceCloud>& clouds, const std::vector<PerceivedView>& views, double voxel) {
  std::map<std::array<std::int64_t, 3>, std::vector<Side>> cells;
  const double same_side = std::cos(kSameSideDeg * kDeg);
  for (std::size_t v = 0; v < clouds.size(); ++v) {
    const SurfaceCloud& c = clouds[v];
    const Eigen::Vector3d eye = views[v].T_base_camera.translation();
    const double frames = std::max(1, views[v].depth.frames);
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      const Eigen::Vector3d p = c.points.col(i), n = c.normals.col(i).normalized();
      const Eigen::Vector3d to_eye = eye - p;
      const double range = to_eye.norm();
      const double cosine = std::max(kMinCosine, n.dot(to_eye) / range);
      const double w = frames * cosine * cosine / std::pow(range, 4);
      const std::array<std::int64_t, 3> key = {static_cast<std::int64_t>(std::floor(p.x() / voxel)),
                                               static_cast<std::int64_t>(std::floor(p.y() / voxel)),
                                               static_cast<std::int64_t>(std::floor(p.z() / voxel))};
      std::vector<Side>& sides = cells[key];
      auto side = std::find_if(sides.begin(), sides.end(), [&](const Side& s) { return s.first_normal.dot(n) >= same_side; });
      if (side == sides.end()) {
        sides.push_back(Side{n});
        side = sides.end() - 1;
      }
      side->sum_p += w * p;
      side->sum_n += w * n;
      side->sum_w += w;
      side->sum_reliable += c.reliable.empty() || c.reliable[static_cast<std::size_t>(i)] ? w : 0.0;
    }
  }
  std::size_t count = 0;
  for (const auto& [key, sides] : cells) count += sides.size();
  SurfaceCloud out;
  out.points.resize(3, static_cast<Eigen::Index>(count));
  out.normals.resize(3, static_cast<Eigen::Index>(count));
  out.reliable.resize(count);
  out.width = static_cast<int>(count);
  Eigen::Index k = 0;
  for (const auto& [key, sides] : cells) {
    for (const Side& s : sides) {
      out.points.col(k) = s.sum_p / s.sum_w;
      out.normals.col(k) = s.sum_n.normalized();
      out.reliable[static_cast<std::size_t>(k)] = s.sum_reliable >= 0.5 * s.sum_w ? 1 : 0;
      ++k;
    }
  }
  return out;
}

SurfaceCloud Concatenate(const std::vector<SurfaceCloud>& clouds) {
  SurfaceCloud out;
  Eigen::Index n = 0;
  for (const SurfaceCloud& c : clouds) n += c.size();
  out.points.resize(3, n);
  out.normals.resize(3, n);
  Eigen::Index k = 0;
  for (const SurfaceCloud& c : clouds) {
    out.points.middleCols(k, c.size()) = c.points;
    out.normals.middleCols(k, c.size()) = c.normals;
    for (Eigen::Index i = 0; i < c.size(); ++i) {
      out.reliable.push_back(c.reliable.empty() ? 1 : c.reliable[static_cast<std::size_t>(i)]);
    }
    k += c.size();
  }
  out.width = static_cast<int>(n);
  return out;
}

}  // namespace

nlohmann::json PerceivedView::ToJson() const {
  std::vector<double> T, C;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      T.push_back(T_base_camera.matrix()(r, c));
      C.push_back(correction.matrix()(r, c));
    }
  }
  return {{"name", name},
          {"points", points},
          {"frames", depth.frames},
          {"refined", refined},
          {"pinned_directions", pinned_directions},
          {"note", note},
          {"correction_m", correction_m},
          {"correction_deg", correction_deg},
          {"overlap_points", overlap},
          {"overlap_rms_before_m", overlap_rms_before_m},
          {"overlap_rms_after_m", overlap_rms_after_m},
          {"correction_row_major", C},
          {"T_base_camera_row_major", T}};
}

PerceptionResult PerceiveViews(const Capture& capture, const PerceptionOptions& options) {
  options.Validate();
  if (capture.views.empty()) throw InputError(fmt::format("capture {}: has no views", capture.folder.string()));
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  std::vector<SurfaceCloud> clouds;
  for (const Capture& view : capture.views) {
    const std::string name = view.folder.filename().string();
    if (!view.T_base_camera) {
      throw InputError(fmt::format("{}: a view of a multi-view capture needs its extrinsics.json (its pose is where "
                                   "registration starts)",
                                   view.folder.string()));
    }
    PerceptionResult one = PerceiveCapture(view, options);
    PerceivedView pv;
    pv.name = name;
    pv.camera = view.camera;
    pv.T_base_camera = *view.T_base_camera;
    pv.depth = one.depth ? std::move(*one.depth) : ToDepthMap(view.frames.front(), view.camera);
    pv.points = one.cloud.size();
    for (const StageCount& s : one.stages) result.stages.push_back({name + "/" + s.stage, s.kept, s.seconds});
    if (result.views.empty()) {
      result.table = one.table;
      result.clusters = one.clusters;
      result.selected_cluster = one.selected_cluster;
    } else {
      internal::RegisterView(one.cloud, Concatenate(clouds), options, pv);
      if (pv.refined) {
        one.cloud = Transformed(one.cloud, pv.correction);
        pv.T_base_camera = pv.correction * pv.T_base_camera;
        spdlog::info("perceive: view {} refined by {:.2f} mm / {:.3f} deg in the {} of 6 directions its overlap pins "
                     "down; overlap {} points, point-to-plane RMS {:.3f} -> {:.3f} mm",
                     name, pv.correction_m * 1e3, pv.correction_deg, pv.pinned_directions, pv.overlap,
                     pv.overlap_rms_before_m * 1e3, pv.overlap_rms_after_m * 1e3);
      } else {
        spdlog::warn("perceive: view {} kept at its recorded pose: {}", name, pv.note);
      }
    }
    clouds.push_back(std::move(one.cloud));
    result.views.push_back(std::move(pv));
  }
  rec("registered", std::count_if(result.views.begin(), result.views.end(), [](const auto& v) { return v.refined; }));
  result.cloud = options.voxel_size > 0.0 ? Merge(clouds, result.views, options.voxel_size) : Concatenate(clouds);
  rec("merged", result.cloud.size());
  return result;
}

}  // namespace glide
