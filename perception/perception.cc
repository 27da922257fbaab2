// Depth frames and cloud files to surface points with outward normals (docs/perception.md).
//
// Organized chain (depth frame, organized cloud), all in the sensor frame until the end:
//   valid pixels -> depth-edge removal (OpenCV 3x3 min/max of the range image) -> ROI mask
//   -> table RANSAC on a strided sample -> OrganizedConnectedComponentSegmentation
//   -> workpiece selection -> fill isolated dropouts (normals only)
//   -> plane-fit normals over pixel windows, one-sided at folds (organized_normals.h), on
//      the workpiece's pixels (the rest NaN, grid kept)
//   -> voxel grid that splits voxels across folds (averages positions, normals, reliability
//      per face)
//   -> StatisticalOutlierRemoval on the voxels -> base frame.
// Unorganized chain: ROI -> table RANSAC -> kd-tree EuclideanClusterExtraction -> selection
//   -> StatisticalOutlierRemoval -> VoxelGrid -> k-NN PCA normals (NormalEstimation).

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <pcl/features/normal_3d.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/euclidean_cluster_comparator.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/organized_connected_component_segmentation.h>
#include <pcl/segmentation/sac_segmentation.h>

#include "io/error.h"
#include "perception/organized_normals.h"
#include "perception/perception.h"
#include "perception/stage_log.h"

namespace glide {
namespace {

using CloudXYZ = pcl::PointCloud<pcl::PointXYZ>;
using CloudPN = pcl::PointCloud<pcl::PointNormal>;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// Two planes closer than this in direction count as parallel (a table and a flat part on it).
constexpr double kParallelPlaneDeg = 10.0;
// At most this many nested parallel planes are looked for beyond the first one.
constexpr int kMaxPlaneSearches = 3;

bool Finite(const pcl::PointXYZ& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z); }

// ---------------------------------------------------------------- plane search

struct Plane {
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  double d = 0.0;
  [[nodiscard]] double Distance(const Eigen::Vector3d& p) const { return n.dot(p) + d; }
};

// RANSAC (PCL SACSegmentation, fixed seed: the same result every run) on at most
// `sample_points` of `indices`, taken at a fixed stride, then refined by least squares.
std::optional<Plane> FitPlane(const CloudXYZ& cloud, const std::vector<int>& indices, const PerceptionOptions& o) {
  if (indices.size() < 3) return std::nullopt;
  auto sample = std::make_shared<CloudXYZ>();
  const std::size_t stride = std::max<std::size_t>(1, indices.size() / static_cast<std::size_t>(o.plane_sample_points));
  for (std::size_t i = 0; i < indices.size(); i += stride) sample->push_back(cloud[indices[i]]);
  pcl::SACSegmentation<pcl::PointXYZ> seg;
  seg.setModelType(pcl::SACMODEL_PLANE);
  seg.setMethodType(pcl::SAC_RANSAC);
  seg.setDistanceThreshold(o.plane_distance);
  seg.setMaxIterations(o.plane_max_iterations);
  seg.setOptimizeCoefficients(true);
  seg.setInputCloud(sample);
  pcl::PointIndices inliers;
  pcl::ModelCoefficients coefficients;
  seg.segment(inliers, coefficients);
  if (inliers.indices.size() < 3 || coefficients.values.size() != 4) return std::nullopt;
  Plane plane;
  plane.n = Eigen::Vector3d(coefficients.values[0], coefficients.values[1], coefficients.values[2]);
  const double norm = plane.n.norm();
  if (!(norm > 0.0)) return std::nullopt;
  plane.n /= norm;
  plane.d = coefficients.values[3] / norm;
  return plane;
}

struct TableSearch {
  Plane plane;
  long long inliers = 0;
  double fraction = 0.0;
};

long long CountInBand(const CloudXYZ& cloud, const std::vector<int>& indices, const Plane& plane, double band) {
  long long count = 0;
  for (int i : indices) {
    if (std::abs(plane.Distance(cloud[i].getVector3fMap().cast<double>())) <= band) ++count;
  }
  return count;
}

// Finds the table: the largest plane, unless a further large plane parallel to it lies
// beyond it (a flat part lying on the table, a box top): the table supports everything,
// so it is the farthest large plane. `orient_up(plane)` flips the normal toward the
// objects' side. Returns nullopt if no plane holds min_plane_fraction of the points.
template <typename Orient>
std::optional<TableSearch> FindTable(const CloudXYZ& cloud, const std::vector<int>& candidates,
                                     const PerceptionOptions& o, Orient orient_up, std::string* why) {
  const double total = static_cast<double>(candidates.size());
  auto first = FitPlane(cloud, candidates, o);
  if (!first) {
    *why = "RANSAC found no plane at all";
    return std::nullopt;
  }
  orient_up(*first);
  TableSearch best{*first, CountInBand(cloud, candidates, *first, o.plane_distance), 0.0};
  best.fraction = best.inliers / total;
  if (best.fraction < o.min_plane_fraction) {
    *why = fmt::format("the best plane holds {} of {} points ({:.1f}%), fewer than min_plane_fraction = {:.1f}%",
                       best.inliers, candidates.size(), 100.0 * best.fraction, 100.0 * o.min_plane_fraction);
    return std::nullopt;
  }
  for (int search = 0; search < kMaxPlaneSearches; ++search) {
    std::vector<int> beyond;
    for (int i : candidates) {
      if (best.plane.Distance(cloud[i].getVector3fMap().cast<double>()) < -o.plane_distance) beyond.push_back(i);
    }
    if (static_cast<double>(beyond.size()) < o.min_plane_fraction * total) break;
    auto next = FitPlane(cloud, beyond, o);
    if (!next) break;
    orient_up(*next);
    const double angle = std::acos(std::clamp(next->n.dot(best.plane.n), -1.0, 1.0)) * 180.0 / M_PI;
    const long long inliers = CountInBand(cloud, candidates, *next, o.plane_distance);
    if (angle > kParallelPlaneDeg || inliers < o.min_plane_fraction * total) break;
    spdlog::debug("perceive: a larger-distance parallel plane ({} points) lies beyond the first; it is the table",
                  inliers);
    best = TableSearch{*next, inliers, inliers / total};
  }
  return best;
}

// ---------------------------------------------------------------- clusters

struct Cluster {
  std::vector<int> indices;
  ClusterSummary summary;
};

void Summarize(const CloudXYZ& cloud, const std::optional<Plane>& plane, const Eigen::Isometry3d& T_out_cloud,
               Cluster& cluster) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (int i : cluster.indices) {
    const Eigen::Vector3d p = cloud[i].getVector3fMap().cast<double>();
    sum += p;
    if (plane) {
      const double h = plane->Distance(p);
      lo = std::min(lo, h);
      hi = std::max(hi, h);
    }
  }
  Eigen::AlignedBox3d box;
  for (int i : cluster.indices) box.extend(T_out_cloud * Eigen::Vector3d(cloud[i].getVector3fMap().cast<double>()));
  cluster.summary.points = static_cast<long long>(cluster.indices.size());
  cluster.summary.centroid = T_out_cloud * (sum / static_cast<double>(cluster.indices.size()));
  cluster.summary.extent = box.sizes();
  cluster.summary.min_height = plane ? lo : 0.0;
  cluster.summary.max_height = plane ? hi : 0.0;
}

// Sorts clusters largest first and picks the one nearest `seed_cloud` (cloud frame), or the largest.
int SelectCluster(std::vector<Cluster>& clusters, const CloudXYZ& cloud, const std::optional<Eigen::Vector3d>& seed_cloud) {
  std::stable_sort(clusters.begin(), clusters.end(),
                   [](const Cluster& a, const Cluster& b) { return a.indices.size() > b.indices.size(); });
  if (!seed_cloud) return 0;
  int best = 0;
  double best_distance = std::numeric_limits<double>::infinity();
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    for (int i : clusters[c].indices) {
      const double dist = (cloud[i].getVector3fMap().cast<double>() - *seed_cloud).squaredNorm();
      if (dist < best_distance) {
        best_distance = dist;
        best = static_cast<int>(c);
      }
    }
  }
  spdlog::info("perceive: seed is {:.4f} m from cluster {} ({} points)", std::sqrt(best_distance), best,
               clusters[static_cast<std::size_t>(best)].indices.size());
  return best;
}

void CopyClusters(const std::vector<Cluster>& clusters, int selected, PerceptionResult& result) {
  for (const auto& c : clusters) result.clusters.push_back(c.summary);
  result.selected_cluster = selected;
  // Each cluster, so that a user can choose another with --seed.
  for (std::size_t k = 0; k < clusters.size(); ++k) {
    const ClusterSummary& s = clusters[k].summary;
    spdlog::info("perceive: cluster {}{}: {} points, centroid ({:.3f}, {:.3f}, {:.3f}) m, extent {:.3f} x {:.3f} x {:.3f} m",
                 k, static_cast<int>(k) == selected ? " (workpiece)" : "", s.points, s.centroid.x(), s.centroid.y(),
                 s.centroid.z(), s.extent.x(), s.extent.y(), s.extent.z());
  }
}

// A camera looking at a workpiece on a table sees the table from above: its normal within this
// of the optical axis. A floor seen along a tunnel or a wall beside the scene lie beyond it.
constexpr double kMaxTableViewDeg = 70.0;

// Organized input: whether a plane holding `fraction` of the points is the table: a majority
// of the points, or at least a third of the valid pixels of the frame's bottom tenth of rows
// seen from above (kMaxTableViewDeg). When it is not, `why` says why.
bool IsTable(const CloudXYZ& cloud, const std::vector<int>& candidates, const Plane& plane, double fraction,
             const PerceptionOptions& o, std::string& why) {
  if (fraction >= o.min_table_majority) return true;
  const auto bottom_row = static_cast<int>(std::floor(0.9 * cloud.height));
  long long bottom = 0, on_plane = 0;
  for (int i : candidates) {
    if (i / static_cast<int>(cloud.width) < bottom_row) continue;
    ++bottom;
    if (std::abs(plane.Distance(cloud[i].getVector3fMap().cast<double>())) <= o.plane_distance) ++on_plane;
  }
  const double view_deg = std::acos(std::min(1.0, std::abs(plane.n.z()))) * 180.0 / M_PI;  // sensor z: the optical axis
  if (bottom == 0 || 3 * on_plane < bottom) {
    why = fmt::format("holds {} of the {} valid pixels of the frame's bottom rows", on_plane, bottom);
    return false;
  }
  if (view_deg > kMaxTableViewDeg) {
    why = fmt::format("is seen edge-on (its normal {:.1f} deg from the optical axis)", view_deg);
    return false;
  }
  return true;
}

// ---------------------------------------------------------------- output helpers

// VoxelGrid over points with normals; `curvature` carries the reliability flag (0/1) so that
// the voxel average is the share of reliable samples. Normals of samples without one are 0.
CloudPN Voxelize(const std::shared_ptr<CloudPN>& input, double voxel_size) {
  if (voxel_size <= 0.0) return *input;
  CloudPN out;
  pcl::VoxelGrid<pcl::PointNormal> grid;
  grid.setInputCloud(input);
  const auto leaf = static_cast<float>(voxel_size);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setDownsampleAllData(true);
  grid.filter(out);
  return out;
}

// A voxel whose samples' normals spread wider than this straddles a fold: it is split.
constexpr double kVoxelSplitDeg = 30.0;

// Voxel grid over points with normals that does not average across folds: the samples of a
// voxel (cubes of voxel_size, as PCL's VoxelGrid) whose normals differ by more than
// kVoxelSplitDeg from their mean are split in two by 2-means on the normals (seeds: the
// sample farthest from the mean and the one farthest from that), and each part gives its
// own point: its centroid, mean normal and mean reliability (curvature). Samples without a
// normal (0, 0, 0) follow the larger part. A voxel across the crease between a top face
// and a side wall thus yields a point on each face instead of one in the corner with a
// normal halfway between (PCL's VoxelGrid averages every field).
CloudPN VoxelizeByFace(const CloudPN& input, double voxel_size) {
  if (voxel_size <= 0.0 || input.empty()) return input;
  const double inv = 1.0 / voxel_size;
  struct Keyed {
    std::array<std::int64_t, 3> key;
    std::uint32_t index;
  };
  std::vector<Keyed> keyed;
  keyed.reserve(input.size());
  for (std::size_t i = 0; i < input.size(); ++i) {
    const auto& p = input[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    keyed.push_back({{static_cast<std::int64_t>(std::floor(p.x * inv)), static_cast<std::int64_t>(std::floor(p.y * inv)),
                      static_cast<std::int64_t>(std::floor(p.z * inv))},
                     static_cast<std::uint32_t>(i)});
  }
  std::sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
    return a.key != b.key ? a.key < b.key : a.index < b.index;
  });
  const float cos_split = static_cast<float>(std::cos(kVoxelSplitDeg * M_PI / 180.0));
  CloudPN out;
  out.reserve(keyed.size() / 2 + 1);
  std::vector<std::uint32_t> members;
  std::vector<std::uint8_t> part;
  auto emit = [&](std::uint8_t which) {
    pcl::PointNormal q;
    Eigen::Vector3f sum_p = Eigen::Vector3f::Zero();
    Eigen::Vector3f sum_n = Eigen::Vector3f::Zero();
    float sum_c = 0.0f;
    int count = 0;
    for (std::size_t k = 0; k < members.size(); ++k) {
      if (part[k] != which) continue;
      const auto& p = input[members[k]];
      sum_p += p.getVector3fMap();
      sum_n += p.getNormalVector3fMap();
      sum_c += p.curvature;
      ++count;
    }
    if (count == 0) return;
    q.getVector3fMap() = sum_p / static_cast<float>(count);
    q.getNormalVector3fMap() = sum_n / static_cast<float>(count);
    q.curvature = sum_c / static_cast<float>(count);
    out.push_back(q);
  };
  for (std::size_t begin = 0; begin < keyed.size();) {
    std::size_t end = begin;
    members.clear();
    while (end < keyed.size() && keyed[end].key == keyed[begin].key) members.push_back(keyed[end++].index);
    begin = end;
    part.assign(members.size(), 0);
    // Spread of the unit normals about their mean.
    Eigen::Vector3f mean = Eigen::Vector3f::Zero();
    for (std::uint32_t i : members) mean += input[i].getNormalVector3fMap();
    const bool any_normal = mean.squaredNorm() > 0.0f;
    if (any_normal) mean.normalize();
    int far = -1;
    float far_cos = cos_split;
    for (std::size_t k = 0; k < members.size() && any_normal; ++k) {
      const Eigen::Vector3f n = input[members[k]].getNormalVector3fMap();
      if (n.squaredNorm() == 0.0f) continue;
      const float c = n.dot(mean);
      if (c < far_cos) {
        far_cos = c;
        far = static_cast<int>(k);
      }
    }
    if (far < 0) {  // one face
      emit(0);
      continue;
    }
    // 2-means on the normals: seed b = the farthest from the mean, seed a = the farthest from b.
    Eigen::Vector3f b = input[members[static_cast<std::size_t>(far)]].getNormalVector3fMap();
    Eigen::Vector3f a = b;
    float lowest = 2.0f;
    for (std::uint32_t i : members) {
      const Eigen::Vector3f n = input[i].getNormalVector3fMap();
      if (n.squaredNorm() > 0.0f && n.dot(b) < lowest) {
        lowest = n.dot(b);
        a = n;
      }
    }
    for (int iteration = 0; iteration < 3; ++iteration) {
      Eigen::Vector3f sum_a = Eigen::Vector3f::Zero();
      Eigen::Vector3f sum_b = Eigen::Vector3f::Zero();
      for (std::size_t k = 0; k < members.size(); ++k) {
        const Eigen::Vector3f n = input[members[k]].getNormalVector3fMap();
        if (n.squaredNorm() == 0.0f) continue;
        part[k] = n.dot(b) > n.dot(a) ? 1 : 0;
        (part[k] ? sum_b : sum_a) += n;
      }
      if (sum_a.squaredNorm() == 0.0f || sum_b.squaredNorm() == 0.0f) break;
      a = sum_a.normalized();
      b = sum_b.normalized();
    }
    // Samples without a normal follow the larger part.
    const auto in_b = std::count(part.begin(), part.end(), std::uint8_t{1});
    const std::uint8_t larger = 2 * in_b > static_cast<std::ptrdiff_t>(part.size()) ? 1 : 0;
    for (std::size_t k = 0; k < members.size(); ++k) {
      if (input[members[k]].getNormalVector3fMap().squaredNorm() == 0.0f) part[k] = larger;
    }
    emit(0);
    emit(1);
  }
  return out;
}

// A point SOR flags is kept if at least this many others lie within kSurfaceRadiusVoxels
// voxels: half of the ~12 a full patch of voxel spacing holds within 2 voxels, more than a
// lone pixel's or a short streak's.
constexpr int kSurfaceNeighbours = 6;
constexpr double kSurfaceRadiusVoxels = 2.0;

CloudPN RemoveOutliers(const std::shared_ptr<CloudPN>& input, const PerceptionOptions& o) {
  if (o.outlier_neighbours <= 0 || input->size() <= static_cast<std::size_t>(o.outlier_neighbours)) return *input;
  CloudPN out;
  pcl::StatisticalOutlierRemoval<pcl::PointNormal> sor;
  sor.setInputCloud(input);
  sor.setMeanK(o.outlier_neighbours);
  sor.setStddevMulThresh(o.outlier_stddev);
  pcl::Indices kept;
  sor.filter(kept);
  std::vector<std::uint8_t> keep(input->size(), 0);
  for (int k : kept) keep[static_cast<std::size_t>(k)] = 1;
  // SOR flags points whose mean distance to their k nearest is far above the rest's; on a
  // wall seen at a grazing angle the points form a strip a few voxels high, and its points
  // are flagged too. A flagged point with kSurfaceNeighbours points within
  // kSurfaceRadiusVoxels voxels lies on a surface patch, not off it, and stays.
  pcl::search::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud(input);
  pcl::Indices found;
  std::vector<float> distances;
  const auto radius = static_cast<float>(kSurfaceRadiusVoxels * o.voxel_size);
  for (std::size_t i = 0; i < input->size(); ++i) {
    if (keep[i] || !(radius > 0.0f)) continue;
    if (tree.radiusSearch((*input)[i], radius, found, distances) > kSurfaceNeighbours) keep[i] = 1;  // (itself counted)
  }
  for (std::size_t i = 0; i < input->size(); ++i) {
    if (keep[i]) out.push_back((*input)[i]);
  }
  return out;
}

// Re-normalises averaged normals; a voxel is reliable if most of its samples were and its
// samples agree (|mean normal| >= 0.5). Voxels with no normal get a k-NN PCA normal over the
// output cloud (flagged unreliable), oriented by `orient(point, normal)`.
template <typename Orient>
SurfaceCloud FinishCloud(CloudPN& cloud, int pca_neighbours, const Eigen::Isometry3d& T_out_cloud, Orient orient) {
  std::vector<int> missing;
  std::vector<std::uint8_t> reliable(cloud.size(), 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    auto& p = cloud[i];
    Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    const float norm = n.norm();
    if (!std::isfinite(norm) || norm < 1e-3f) {
      missing.push_back(static_cast<int>(i));
      continue;
    }
    reliable[i] = (p.curvature >= 0.5f && norm >= 0.5f) ? 1 : 0;
    n /= norm;
    p.normal_x = n.x();
    p.normal_y = n.y();
    p.normal_z = n.z();
  }
  if (!missing.empty() && cloud.size() >= 3) {
    auto xyz = std::make_shared<CloudXYZ>();
    for (const auto& p : cloud) xyz->push_back(pcl::PointXYZ(p.x, p.y, p.z));
    pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimator;
    estimator.setInputCloud(xyz);
    estimator.setIndices(std::make_shared<pcl::Indices>(missing.begin(), missing.end()));
    estimator.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    estimator.setKSearch(std::min<int>(pca_neighbours, static_cast<int>(cloud.size())));
    pcl::PointCloud<pcl::Normal> normals;
    estimator.compute(normals);
    for (std::size_t k = 0; k < missing.size(); ++k) {
      auto& p = cloud[missing[k]];
      p.normal_x = normals[k].normal_x;
      p.normal_y = normals[k].normal_y;
      p.normal_z = normals[k].normal_z;
    }
    spdlog::debug("perceive: {} voxels had no organized normal; PCA fallback, flagged unreliable", missing.size());
  }
  SurfaceCloud out;
  out.points.resize(3, static_cast<Eigen::Index>(cloud.size()));
  out.normals.resize(3, static_cast<Eigen::Index>(cloud.size()));
  out.reliable = reliable;
  out.width = static_cast<int>(cloud.size());
  out.height = 1;
  Eigen::Index kept = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    const Eigen::Vector3d x(p.x, p.y, p.z);
    Eigen::Vector3d n(p.normal_x, p.normal_y, p.normal_z);
    if (!x.allFinite()) continue;
    if (!n.allFinite() || n.norm() < 1e-6) {
      // Not even PCA gave a direction (degenerate neighbourhood): no trustworthy point.
      continue;
    }
    n.normalize();
    n = orient(x, n);
    out.points.col(kept) = T_out_cloud * x;
    out.normals.col(kept) = T_out_cloud.linear() * n;
    out.reliable[static_cast<std::size_t>(kept)] = reliable[i];
    ++kept;
  }
  out.points.conservativeResize(3, kept);
  out.normals.conservativeResize(3, kept);
  out.reliable.resize(static_cast<std::size_t>(kept));
  out.width = static_cast<int>(kept);
  return out;
}

bool InsideRoi(const Eigen::Vector3d& p_out, const PerceptionOptions& o) {
  if (!o.roi_min) return true;
  return (p_out.array() >= o.roi_min->array()).all() && (p_out.array() <= o.roi_max->array()).all();
}

// ---------------------------------------------------------------- organized chain

// `cloud`: organized, sensor frame (sensor at the origin), NaN where there is no reading.
// `T_out_sensor`: maps sensor-frame points into the output frame (base frame for captures).
void PerceiveOrganized(CloudXYZ cloud, const Eigen::Isometry3d& T_out_sensor, const PerceptionOptions& o,
                       const std::string& what, PerceptionResult& result, internal::StageRecorder& rec) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  const std::size_t n = cloud.size();

  // Edge / flying-pixel removal: a pixel whose range differs from a valid 8-neighbour by more
  // than edge_jump_ratio * range lies on a depth discontinuity (mixed pixel, grazing surface).
  cv::Mat range(h, w, CV_32F);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const auto& p = cloud[static_cast<std::size_t>(v) * w + u];
      range.at<float>(v, u) = Finite(p) ? p.getVector3fMap().norm() : 0.0f;
    }
  }
  std::vector<std::uint8_t> keep(n, 0);  // pixel goes on to segmentation and output
  if (o.edge_jump_ratio > 0.0) {
    cv::Mat range_for_min = range.clone();
    range_for_min.setTo(std::numeric_limits<float>::max(), range == 0.0f);
    cv::Mat local_max;
    cv::Mat local_min;
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
    cv::dilate(range, local_max, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::erode(range_for_min, local_min, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
              cv::Scalar(std::numeric_limits<float>::max()));
    const auto ratio = static_cast<float>(o.edge_jump_ratio);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const float r = range.at<float>(v, u);
        if (r <= 0.0f) continue;
        const float limit = ratio * r;
        keep[static_cast<std::size_t>(v) * w + u] =
            (local_max.at<float>(v, u) - r <= limit && r - local_min.at<float>(v, u) <= limit) ? 1 : 0;
      }
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) keep[i] = Finite(cloud[i]) ? 1 : 0;
  }
  // Edge pixels leave the cloud altogether: they must not feed the normals either.
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) cloud[i].x = cloud[i].y = cloud[i].z = kNaN;
  }
  rec("edge_filter", std::count(keep.begin(), keep.end(), 1));

  if (o.roi_min) {
    for (std::size_t i = 0; i < n; ++i) {
      if (keep[i] && !InsideRoi(T_out_sensor * cloud[i].getVector3fMap().cast<double>(), o)) keep[i] = 0;
    }
    rec("roi", std::count(keep.begin(), keep.end(), 1));
  }

  const double cos_view = std::cos(o.max_view_angle_deg * M_PI / 180.0);

  // Table plane.
  std::vector<int> candidates;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) candidates.push_back(static_cast<int>(i));
  }
  if (candidates.empty()) {
    throw InputError(fmt::format("{}: no valid point is left after the edge filter and the region of interest", what));
  }
  std::optional<Plane> table;
  std::optional<TableSearch> table_found;
  if (o.remove_table) {
    std::string why;
    auto toward_sensor = [](Plane& p) {
      if (p.d < 0.0) {  // the sensor (origin) must be on the positive side
        p.n = -p.n;
        p.d = -p.d;
      }
    };
    const auto found = FindTable(cloud, candidates, o, toward_sensor, &why);
    if (!found) {
      throw InputError(fmt::format("{}: no table plane found: {} (pass --no-table for a scene without one)", what, why));
    }
    std::string not_table;
    if (IsTable(cloud, candidates, found->plane, found->fraction, o, not_table)) {
      table_found = found;
    } else {
      spdlog::info("perceive: no table: the largest plane holds {:.1f}% of the points (a table holds at least {:.0f}%, "
                   "or fills the frame's bottom rows seen from above) and {}; nothing is removed",
                   100.0 * found->fraction, 100.0 * o.min_table_majority, not_table);
    }
  }
  if (table_found) {
    const auto& found = table_found;
    table = found->plane;
    TablePlane info;
    info.normal = T_out_sensor.linear() * found->plane.n;
    info.offset = found->plane.d - info.normal.dot(T_out_sensor.translation());
    info.inliers = found->inliers;
    info.inlier_fraction = found->fraction;
    result.table = info;
    spdlog::info("perceive: table plane holds {:.1f}% of the points", 100.0 * found->fraction);
    for (int i : candidates) {
      if (table->Distance(cloud[static_cast<std::size_t>(i)].getVector3fMap().cast<double>()) <= o.plane_distance) {
        keep[static_cast<std::size_t>(i)] = 0;
      }
    }
    rec("table_removed", std::count(keep.begin(), keep.end(), 1));
  }

  // Connected components on the pixel grid (PCL's organized segmentation): neighbours join
  // when closer than cluster_tolerance * depth^2.
  auto segment_input = std::make_shared<CloudXYZ>(cloud);
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) (*segment_input)[i].x = (*segment_input)[i].y = (*segment_input)[i].z = kNaN;
  }
  auto comparator = std::make_shared<pcl::EuclideanClusterComparator<pcl::PointXYZ, pcl::Label>>();
  comparator->setInputCloud(segment_input);
  comparator->setDistanceThreshold(static_cast<float>(o.cluster_tolerance), true);
  pcl::OrganizedConnectedComponentSegmentation<pcl::PointXYZ, pcl::Label> segmentation(comparator);
  segmentation.setInputCloud(segment_input);
  pcl::PointCloud<pcl::Label> labels;
  std::vector<pcl::PointIndices> components;
  segmentation.segment(labels, components);
  std::vector<Cluster> clusters;
  for (auto& component : components) {
    if (component.indices.size() < static_cast<std::size_t>(o.min_cluster_points)) continue;
    Cluster c;
    c.indices.assign(component.indices.begin(), component.indices.end());
    Summarize(cloud, table, T_out_sensor, c);
    clusters.push_back(std::move(c));
  }
  if (clusters.empty()) {
    throw InputError(fmt::format("{}: no cluster of at least {} points {}", what, o.min_cluster_points,
                                 table ? "above the table" : "in the frame"));
  }
  std::optional<Eigen::Vector3d> seed_sensor;
  if (o.seed) seed_sensor = T_out_sensor.inverse() * *o.seed;
  const int selected = SelectCluster(clusters, cloud, seed_sensor);
  CopyClusters(clusters, selected, result);
  const auto& chosen = clusters[static_cast<std::size_t>(selected)].indices;
  spdlog::info("perceive: {} clusters, workpiece = cluster {}", clusters.size(), selected);
  rec("workpiece_cluster", static_cast<long long>(chosen.size()));

  CloudXYZ workpiece(cloud.width, cloud.height, pcl::PointXYZ(kNaN, kNaN, kNaN));
  workpiece.is_dense = false;
  for (int i : chosen) workpiece[static_cast<std::size_t>(i)] = cloud[static_cast<std::size_t>(i)];
  // Fill isolated single-pixel dropouts (all four 4-neighbours valid and within the edge
  // ratio of each other) with their mean, so the normal windows are not cut there.
  // Filled pixels serve the normals only; they are never output. (By hand: a 4-neighbour
  // test on the grid, nothing PCL or OpenCV offers directly.)
  auto filled = std::make_shared<CloudXYZ>(workpiece);
  long long filled_count = 0;
  const float fill_ratio = o.edge_jump_ratio > 0.0 ? static_cast<float>(o.edge_jump_ratio) : 0.02f;
  for (int v = 1; v + 1 < h; ++v) {
    for (int u = 1; u + 1 < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      if (Finite(workpiece[i])) continue;
      const std::size_t nb[4] = {i - 1, i + 1, i - static_cast<std::size_t>(w), i + static_cast<std::size_t>(w)};
      float lo = std::numeric_limits<float>::max();
      float hi = 0.0f;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      bool ok = true;
      for (std::size_t j : nb) {
        if (!Finite(workpiece[j])) {
          ok = false;
          break;
        }
        const float r = workpiece[j].getVector3fMap().norm();
        lo = std::min(lo, r);
        hi = std::max(hi, r);
        sum += workpiece[j].getVector3fMap();
      }
      if (!ok || hi - lo > fill_ratio * lo) continue;
      (*filled)[i].getVector3fMap() = sum / 4.0f;
      ++filled_count;
    }
  }
  spdlog::debug("perceive: filled {} isolated dropouts for the normals", filled_count);

  // Normals on the organized cloud, before anything breaks its organisation. Only the
  // workpiece's pixels are finite, so windows at its rim use its own pixels alone (the
  // integral images count finite points only) instead of blending in the table; at its
  // folds (top to side wall) a one-sided window replaces the centred one.
  // The estimator runs on the workpiece's bounding box in the image (plus a margin wider
  // than the window), an organized sub-cloud: everything outside is NaN anyway, so the
  // normals are the same as on the whole frame, at a fraction of the cost.
  const auto max_variation = static_cast<float>(o.max_surface_variation);
  pcl::PointCloud<pcl::Normal> normals(cloud.width, cloud.height,
                                       pcl::Normal(kNaN, kNaN, kNaN));
  // Pixels not output: at a crease (no normal there) or on the rim, within rim_px 4-steps of
  // the workpiece's silhouette (the image border included): their windows are half empty,
  // so their normals are the least certain, and a time-of-flight pixel there mixes the
  // workpiece with what lies behind it. They still count in their neighbours' windows.
  std::vector<std::uint8_t> not_output(cloud.size(), 0);
  {
    int u0 = w, u1 = -1, v0 = h, v1 = -1;
    for (int i : chosen) {
      const int u = i % w;
      const int v = i / w;
      u0 = std::min(u0, u);
      u1 = std::max(u1, u);
      v0 = std::min(v0, v);
      v1 = std::max(v1, v);
    }
    const int margin = static_cast<int>(std::ceil(o.normal_smoothing_px)) + 2;
    u0 = std::max(0, u0 - margin);
    v0 = std::max(0, v0 - margin);
    u1 = std::min(w - 1, u1 + margin);
    v1 = std::min(h - 1, v1 + margin);
    const int bw = u1 - u0 + 1;
    const int bh = v1 - v0 + 1;
    auto window = std::make_shared<CloudXYZ>(static_cast<std::uint32_t>(bw), static_cast<std::uint32_t>(bh));
    window->is_dense = false;
    for (int v = 0; v < bh; ++v) {
      for (int u = 0; u < bw; ++u) {
        (*window)[static_cast<std::size_t>(v) * bw + u] = (*filled)[static_cast<std::size_t>(v + v0) * w + (u + u0)];
      }
    }
    internal::OrganizedNormalOptions normal_options;
    normal_options.half_window = std::max(1, static_cast<int>(o.normal_smoothing_px / 2.0));
    pcl::PointCloud<pcl::Normal> window_normals;
    std::vector<std::uint8_t> at_crease;
    internal::EstimateOrganizedNormals(*window, normal_options, window_normals, &at_crease);
    // Rim: erode the window's finite pixels rim_px times (4-neighbourhood; outside = not finite).
    std::vector<std::uint8_t> inside(window->size(), 0);
    for (std::size_t k = 0; k < window->size(); ++k) inside[k] = Finite((*window)[k]) ? 1 : 0;
    for (int step = 0; step < o.rim_px; ++step) {
      std::vector<std::uint8_t> eroded(inside.size(), 0);
      for (int v = 1; v + 1 < bh; ++v) {
        for (int u = 1; u + 1 < bw; ++u) {
          const std::size_t k = static_cast<std::size_t>(v) * bw + u;
          eroded[k] = inside[k] && inside[k - 1] && inside[k + 1] && inside[k - bw] && inside[k + bw];
        }
      }
      inside.swap(eroded);
    }
    for (int v = 0; v < bh; ++v) {
      for (int u = 0; u < bw; ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * bw + u;
        const std::size_t i = static_cast<std::size_t>(v + v0) * w + (u + u0);
        normals[i] = window_normals[k];
        not_output[i] = !inside[k] || at_crease[k];
      }
    }
  }
  {
    long long with_normal = 0;
    for (int i : chosen) with_normal += std::isfinite(normals[static_cast<std::size_t>(i)].normal_x);
    rec("normals", with_normal);
  }
  // Points with normals and reliability (curvature field) for the voxel grid.
  auto points = std::make_shared<CloudPN>();
  points->reserve(chosen.size());
  for (int i : chosen) {
    if (not_output[static_cast<std::size_t>(i)]) continue;
    const auto& p = cloud[static_cast<std::size_t>(i)];
    const auto& nn = normals[static_cast<std::size_t>(i)];
    pcl::PointNormal q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    const Eigen::Vector3f normal(nn.normal_x, nn.normal_y, nn.normal_z);
    if (normal.allFinite() && normal.norm() > 0.5f) {
      // EstimateOrganizedNormals has already turned the normal toward the sensor.
      const float c = normal.normalized().dot(-p.getVector3fMap().normalized());
      q.normal_x = normal.x();
      q.normal_y = normal.y();
      q.normal_z = normal.z();
      q.curvature = (c >= cos_view && nn.curvature <= max_variation) ? 1.0f : 0.0f;
    } else {
      q.normal_x = q.normal_y = q.normal_z = 0.0f;
      q.curvature = 0.0f;
    }
    points->push_back(q);
  }
  rec("rim_and_creases", static_cast<long long>(points->size()));
  auto voxels = std::make_shared<CloudPN>(VoxelizeByFace(*points, o.voxel_size));
  rec("voxel_grid", static_cast<long long>(voxels->size()));
  CloudPN inliers = RemoveOutliers(voxels, o);
  rec("outlier_filter", static_cast<long long>(inliers.size()));
  result.cloud = FinishCloud(inliers, o.normal_neighbours, T_out_sensor,
                             [](const Eigen::Vector3d& x, const Eigen::Vector3d& nrm) -> Eigen::Vector3d {
                               return nrm.dot(-x) < 0.0 ? Eigen::Vector3d(-nrm) : nrm;
                             });
  rec("output", result.cloud.size());
  if (result.cloud.size() == 0) throw InputError(fmt::format("{}: every point of the workpiece was filtered out", what));
}

// ---------------------------------------------------------------- unorganized chain

PerceptionResult PerceiveUnorganized(const SurfaceCloud& input, const PerceptionOptions& o) {
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  auto cloud = std::make_shared<CloudXYZ>();
  cloud->reserve(static_cast<std::size_t>(input.size()));
  for (Eigen::Index i = 0; i < input.size(); ++i) {
    const Eigen::Vector3d p = input.points.col(i);
    if (p.allFinite()) cloud->push_back(pcl::PointXYZ(p.cast<float>().x(), p.cast<float>().y(), p.cast<float>().z()));
  }
  rec("input_finite", static_cast<long long>(cloud->size()));
  if (cloud->empty()) throw InputError("cloud: no finite point");
  std::vector<int> candidates;
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    if (InsideRoi((*cloud)[i].getVector3fMap().cast<double>(), o)) candidates.push_back(static_cast<int>(i));
  }
  if (o.roi_min) rec("roi", static_cast<long long>(candidates.size()));
  if (candidates.empty()) throw InputError("cloud: no point lies inside the region of interest");

  std::optional<Plane> table;
  if (o.remove_table) {
    // Objects stand on the table: the normal points to the side holding most off-plane points,
    // or toward the viewpoint when one is given.
    auto orient_up = [&](Plane& p) {
      if (o.viewpoint) {
        if (p.Distance(*o.viewpoint) < 0.0) p = Plane{-p.n, -p.d};
        return;
      }
      long long above = 0;
      long long below = 0;
      for (int i : candidates) {
        const double dist = p.Distance((*cloud)[static_cast<std::size_t>(i)].getVector3fMap().cast<double>());
        if (dist > o.plane_distance) ++above;
        if (dist < -o.plane_distance) ++below;
      }
      if (below > above) p = Plane{-p.n, -p.d};
    };
    std::string why;
    const auto found = FindTable(*cloud, candidates, o, orient_up, &why);
    if (!found) throw InputError(fmt::format("cloud: no table plane found: {} (pass --no-table for a cloud without one)", why));
    table = found->plane;
    result.table = TablePlane{found->plane.n, found->plane.d, found->inliers, found->fraction};
    spdlog::info("perceive: table plane holds {:.1f}% of the points", 100.0 * found->fraction);
    std::vector<int> above;
    for (int i : candidates) {
      if (table->Distance((*cloud)[static_cast<std::size_t>(i)].getVector3fMap().cast<double>()) > o.plane_distance) {
        above.push_back(i);
      }
    }
    candidates = std::move(above);
    rec("table_removed", static_cast<long long>(candidates.size()));
  }

  std::vector<pcl::PointIndices> components;
  if (!candidates.empty()) {
    pcl::EuclideanClusterExtraction<pcl::PointXYZ> extraction;
    extraction.setInputCloud(cloud);
    extraction.setIndices(std::make_shared<pcl::Indices>(candidates.begin(), candidates.end()));
    extraction.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    extraction.setClusterTolerance(o.cluster_tolerance);
    extraction.setMinClusterSize(o.min_cluster_points);
    extraction.extract(components);
  }
  std::vector<Cluster> clusters;
  for (auto& component : components) {
    Cluster c;
    c.indices.assign(component.indices.begin(), component.indices.end());
    Summarize(*cloud, table, Eigen::Isometry3d::Identity(), c);
    clusters.push_back(std::move(c));
  }
  if (clusters.empty()) {
    throw InputError(fmt::format("cloud: no cluster of at least {} points {}", o.min_cluster_points,
                                 table ? "above the table" : "in the cloud"));
  }
  const int selected = SelectCluster(clusters, *cloud, o.seed);
  CopyClusters(clusters, selected, result);
  const auto& chosen = clusters[static_cast<std::size_t>(selected)];
  spdlog::info("perceive: {} clusters, workpiece = cluster {}", clusters.size(), selected);
  rec("workpiece_cluster", static_cast<long long>(chosen.indices.size()));

  auto points = std::make_shared<CloudPN>();
  for (int i : chosen.indices) {
    pcl::PointNormal q;
    q.getVector3fMap() = (*cloud)[static_cast<std::size_t>(i)].getVector3fMap();
    q.normal_x = q.normal_y = q.normal_z = q.curvature = 0.0f;
    points->push_back(q);
  }
  auto kept = std::make_shared<CloudPN>(RemoveOutliers(points, o));
  rec("outlier_filter", static_cast<long long>(kept->size()));
  CloudPN voxels = Voxelize(kept, o.voxel_size);
  rec("voxel_grid", static_cast<long long>(voxels.size()));

  // k-NN PCA normals at the voxel centres over the full-density cluster (PCL NormalEstimation).
  auto surface = std::make_shared<CloudXYZ>();
  for (const auto& p : *kept) surface->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  auto centres = std::make_shared<CloudXYZ>();
  for (const auto& p : voxels) centres->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  pcl::PointCloud<pcl::Normal> normals;
  if (!centres->empty()) {
    pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimator;
    estimator.setInputCloud(centres);
    estimator.setSearchSurface(surface);
    estimator.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    estimator.setKSearch(std::min<int>(o.normal_neighbours, static_cast<int>(surface->size())));
    estimator.compute(normals);
  }
  const double max_variation = o.max_surface_variation;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    auto& p = voxels[i];
    p.normal_x = normals[i].normal_x;
    p.normal_y = normals[i].normal_y;
    p.normal_z = normals[i].normal_z;
    p.curvature = (std::isfinite(normals[i].curvature) && normals[i].curvature <= max_variation) ? 1.0f : 0.0f;
  }
  // Outward: toward the viewpoint when given; on a table, away from the cluster's foot (its
  // centroid dropped onto the table), which points along the table normal on top faces and
  // outward on the sides; with neither, away from the cluster's centroid.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : *kept) centroid += p.getVector3fMap().cast<double>();
  centroid /= std::max<double>(1.0, static_cast<double>(kept->size()));
  const Eigen::Vector3d foot = table ? Eigen::Vector3d(centroid - table->Distance(centroid) * table->n) : centroid;
  const std::optional<Eigen::Vector3d> viewpoint = o.viewpoint;
  result.cloud = FinishCloud(voxels, o.normal_neighbours, Eigen::Isometry3d::Identity(),
                             [&](const Eigen::Vector3d& x, const Eigen::Vector3d& nrm) -> Eigen::Vector3d {
                               const Eigen::Vector3d out = viewpoint ? Eigen::Vector3d(*viewpoint - x)
                                                                     : Eigen::Vector3d(x - foot);
                               return nrm.dot(out) < 0.0 ? Eigen::Vector3d(-nrm) : nrm;
                             });
  rec("output", result.cloud.size());
  if (result.cloud.size() == 0) throw InputError("cloud: every point of the workpiece was filtered out");
  return result;
}

}  // namespace

PerceptionResult PerceiveCapture(const Capture& capture, const PerceptionOptions& options) {
  ValidatePerceptionOptions(options);
  const std::string what = capture.folder.empty() ? std::string("capture") : "capture " + capture.folder.string();
  ValidateDepthAgainstCamera(capture.depth, capture.camera, capture.folder);
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
  if (capture.T_base_camera) {
    T_base_camera = *capture.T_base_camera;
  } else {
    spdlog::warn("perceive: {} has no extrinsics.json: using T_base_camera = identity (output in the camera frame)",
                 what);
  }
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  const Eigen::Matrix3Xd p_camera = BackProjectDepth(capture.depth, capture.camera);
  CloudXYZ cloud(static_cast<std::uint32_t>(capture.depth.width), static_cast<std::uint32_t>(capture.depth.height));
  cloud.is_dense = false;
  long long valid = 0;
  for (Eigen::Index i = 0; i < p_camera.cols(); ++i) {
    const Eigen::Vector3d p = p_camera.col(i);
    auto& q = cloud[static_cast<std::size_t>(i)];
    if (p.allFinite() && p.z() > 0.0) {
      q.x = static_cast<float>(p.x());
      q.y = static_cast<float>(p.y());
      q.z = static_cast<float>(p.z());
      ++valid;
    } else {
      q.x = q.y = q.z = kNaN;
    }
  }
  rec("depth_valid", valid);
  if (valid == 0) throw InputError(fmt::format("{}: depth.png has no valid reading (every pixel is 0)", what));
  PerceiveOrganized(std::move(cloud), T_base_camera, options, what, result, rec);
  return result;
}

PerceptionResult PerceiveCloud(const SurfaceCloud& input, const PerceptionOptions& options) {
  ValidatePerceptionOptions(options);
  if (input.points.cols() == 0) throw InputError("cloud: it has no point");
  if (!input.organized()) return PerceiveUnorganized(input, options);
  if (static_cast<Eigen::Index>(input.width) * input.height != input.size()) {
    throw InputError(fmt::format("cloud: organized as {} x {} but holds {} points", input.width, input.height,
                                 input.size()));
  }
  const Eigen::Vector3d viewpoint = options.viewpoint.value_or(Eigen::Vector3d::Zero());
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  CloudXYZ cloud(static_cast<std::uint32_t>(input.width), static_cast<std::uint32_t>(input.height));
  cloud.is_dense = false;
  long long valid = 0;
  for (Eigen::Index i = 0; i < input.size(); ++i) {
    const Eigen::Vector3d p = input.points.col(i) - viewpoint;
    auto& q = cloud[static_cast<std::size_t>(i)];
    if (p.allFinite() && p.norm() > 0.0) {
      q.getVector3fMap() = p.cast<float>();
      ++valid;
    } else {
      q.x = q.y = q.z = kNaN;
    }
  }
  rec("input_finite", valid);
  if (valid == 0) throw InputError("cloud: organized cloud has no finite point");
  Eigen::Isometry3d T_out_sensor = Eigen::Isometry3d::Identity();
  T_out_sensor.translation() = viewpoint;
  PerceiveOrganized(std::move(cloud), T_out_sensor, options, "organized cloud", result, rec);
  return result;
}

}  // namespace glide
