// Depth frames and cloud files to surface points with outward normals (docs/perception.md).
//
// Organized chain (depth frame, organized cloud), all in the sensor frame until the end:
//   valid pixels -> depth-edge removal (OpenCV 3x3 min/max of the range image) -> ROI mask
//   -> table RANSAC on a strided sample -> OrganizedConnectedComponentSegmentation
//   -> workpiece selection -> fill isolated dropouts (normals only)
//   -> plane-fit normals over pixel windows, one-sided at folds (organized_normals.h), on
//      the workpiece's pixels (the rest NaN, grid kept)
//   -> rim and crease pixels left out (rim_px of the silhouette; no normal at a crease)
//   -> voxel grid that splits voxels across folds (averages positions, normals, reliability
//      per face)
//   -> statistical outlier removal (PCL's definition, point_neighbours.h) on the voxels
//   -> base frame.
// Unorganized chain: ROI -> table RANSAC -> kd-tree EuclideanClusterExtraction -> selection
//   -> statistical outlier removal -> VoxelGrid -> k-NN PCA normals (NormalEstimation).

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
#include "perception/point_neighbours.h"
#include "perception/stage_log_internal.h"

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
// The frame's bottom rows, which a camera looking down at a table sees the table in, start
// at this share of the frame's height (the bottom tenth): below the workpiece in any
// framing that keeps the workpiece in view.
constexpr double kTableRowsStart = 0.9;
// A table holds at least 1 / kTableRowsShareDivisor of the bottom rows' valid pixels (a
// third: the workpiece or its shadow may cover the rest).
constexpr long long kTableRowsShareDivisor = 3;

// Organized input: whether a plane holding `fraction` of the points is the table: a majority
// of the points, or at least a third of the valid pixels of the frame's bottom tenth of rows
// seen from above (kMaxTableViewDeg). When it is not, `why` says why.
bool IsTable(const CloudXYZ& cloud, const std::vector<int>& candidates, const Plane& plane, double fraction,
             const PerceptionOptions& o, std::string& why) {
  if (fraction >= o.min_table_majority) return true;
  const auto bottom_row = static_cast<int>(std::floor(kTableRowsStart * cloud.height));
  long long bottom = 0, on_plane = 0;
  for (int i : candidates) {
    if (i / static_cast<int>(cloud.width) < bottom_row) continue;
    ++bottom;
    if (std::abs(plane.Distance(cloud[i].getVector3fMap().cast<double>())) <= o.plane_distance) ++on_plane;
  }
  const double view_deg = std::acos(std::min(1.0, std::abs(plane.n.z()))) * 180.0 / M_PI;  // sensor z: the optical axis
  if (bottom == 0 || kTableRowsShareDivisor * on_plane < bottom) {
    why = fmt::format("holds {} of the {} valid pixels of the frame's bottom rows", on_plane, bottom);
    return false;
  }
  if (view_deg > kMaxTableViewDeg) {
    why = fmt::format("is seen edge-on (its normal {:.1f} deg from the optical axis)", view_deg);
    return false;
  }
  return true;
}

// ---------------------------------------------------------------- oriented points

// Points with normals and, beside them, whether each normal is trusted. A normal of
// (0, 0, 0) is no normal. `reliable` has one entry per point of `cloud` (PCL's point types
// have no field for it).
struct OrientedPoints {
  CloudPN cloud;
  std::vector<std::uint8_t> reliable;

  void Add(const pcl::PointNormal& point, bool trusted) {
    cloud.push_back(point);
    reliable.push_back(trusted ? 1 : 0);
  }
};

// VoxelGrid over points with normals (PCL's, every field averaged).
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
// Lloyd iterations of the 2-means that splits a voxel: the two seeds are already the two
// extremes, so the parts settle within a few.
constexpr int kTwoMeansIterations = 3;

// A sample's voxel (cubes of voxel_size with a corner at the origin, as PCL's VoxelGrid).
struct VoxelKeyed {
  std::array<std::int64_t, 3> key;
  std::uint32_t index;
};

// The samples of `input` with a finite position, sorted by voxel, then by index.
std::vector<VoxelKeyed> SortIntoVoxels(const CloudPN& input, double voxel_size) {
  const double inv = 1.0 / voxel_size;
  std::vector<VoxelKeyed> keyed;
  keyed.reserve(input.size());
  for (std::size_t i = 0; i < input.size(); ++i) {
    const auto& p = input[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    keyed.push_back({{static_cast<std::int64_t>(std::floor(p.x * inv)), static_cast<std::int64_t>(std::floor(p.y * inv)),
                      static_cast<std::int64_t>(std::floor(p.z * inv))},
                     static_cast<std::uint32_t>(i)});
  }
  std::sort(keyed.begin(), keyed.end(), [](const VoxelKeyed& a, const VoxelKeyed& b) {
    return a.key != b.key ? a.key < b.key : a.index < b.index;
  });
  return keyed;
}

// The member of one voxel's samples whose normal is farthest from their mean normal, if
// farther than `cos_split` (as a cosine); -1 when the samples lie on one face.
int FarthestFromMean(const CloudPN& input, const std::vector<std::uint32_t>& members, float cos_split) {
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  for (std::uint32_t i : members) mean += input[i].getNormalVector3fMap();
  if (!(mean.squaredNorm() > 0.0f)) return -1;
  mean.normalize();
  int far = -1;
  float far_cos = cos_split;
  for (std::size_t k = 0; k < members.size(); ++k) {
    const Eigen::Vector3f n = input[members[k]].getNormalVector3fMap();
    if (n.squaredNorm() == 0.0f) continue;
    const float c = n.dot(mean);
    if (c < far_cos) {
      far_cos = c;
      far = static_cast<int>(k);
    }
  }
  return far;
}

// Splits a voxel's members in two (part 0 or 1 each) by 2-means on their normals, seeded
// with b = the member `far` and a = the normal farthest from b. Members without a normal
// follow the larger part.
void SplitByNormal(const CloudPN& input, const std::vector<std::uint32_t>& members, int far,
                   std::vector<std::uint8_t>& part) {
  Eigen::Vector3f b = input[members[static_cast<std::size_t>(far)]].getNormalVector3fMap();
  Eigen::Vector3f a = b;
  float lowest = 2.0f;  // above any cosine
  for (std::uint32_t i : members) {
    const Eigen::Vector3f n = input[i].getNormalVector3fMap();
    if (n.squaredNorm() > 0.0f && n.dot(b) < lowest) {
      lowest = n.dot(b);
      a = n;
    }
  }
  for (int iteration = 0; iteration < kTwoMeansIterations; ++iteration) {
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
  const auto in_b = std::count(part.begin(), part.end(), std::uint8_t{1});
  const std::uint8_t larger = 2 * in_b > static_cast<std::ptrdiff_t>(part.size()) ? 1 : 0;
  for (std::size_t k = 0; k < members.size(); ++k) {
    if (input[members[k]].getNormalVector3fMap().squaredNorm() == 0.0f) part[k] = larger;
  }
}

// One output point for the members of part `which`: their centroid and mean normal, trusted
// when at least half of them were. Nothing when the part is empty.
void EmitPart(const OrientedPoints& input, const std::vector<std::uint32_t>& members,
              const std::vector<std::uint8_t>& part, std::uint8_t which, OrientedPoints& out) {
  Eigen::Vector3f sum_p = Eigen::Vector3f::Zero();
  Eigen::Vector3f sum_n = Eigen::Vector3f::Zero();
  std::size_t trusted = 0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < members.size(); ++k) {
    if (part[k] != which) continue;
    const auto& p = input.cloud[members[k]];
    sum_p += p.getVector3fMap();
    sum_n += p.getNormalVector3fMap();
    trusted += input.reliable[members[k]];
    ++count;
  }
  if (count == 0) return;
  pcl::PointNormal q;
  q.getVector3fMap() = sum_p / static_cast<float>(count);
  q.getNormalVector3fMap() = sum_n / static_cast<float>(count);
  out.Add(q, 2 * trusted >= count);
}

// Voxel grid over points with normals that does not average across folds: the samples of a
// voxel (cubes of voxel_size, as PCL's VoxelGrid) whose normals differ by more than
// kVoxelSplitDeg from their mean are split in two by 2-means on the normals (seeds: the
// sample farthest from the mean and the one farthest from that), and each part gives its
// own point: its centroid, mean normal, and trusted if most of its samples were. Samples
// without a normal (0, 0, 0) follow the larger part. A voxel across the crease between a top
// face and a side wall thus yields a point on each face instead of one in the corner with a
// normal halfway between (PCL's VoxelGrid averages every field).
OrientedPoints VoxelizeByFace(const OrientedPoints& input, double voxel_size) {
  if (voxel_size <= 0.0 || input.cloud.empty()) return input;
  const std::vector<VoxelKeyed> keyed = SortIntoVoxels(input.cloud, voxel_size);
  const float cos_split = static_cast<float>(std::cos(kVoxelSplitDeg * M_PI / 180.0));
  OrientedPoints out;
  out.cloud.reserve(keyed.size() / 2 + 1);
  std::vector<std::uint32_t> members;
  std::vector<std::uint8_t> part;
  for (std::size_t begin = 0; begin < keyed.size();) {
    std::size_t end = begin;
    members.clear();
    while (end < keyed.size() && keyed[end].key == keyed[begin].key) members.push_back(keyed[end++].index);
    begin = end;
    part.assign(members.size(), 0);
    const int far = FarthestFromMean(input.cloud, members, cos_split);
    if (far < 0) {  // one face
      EmitPart(input, members, part, 0, out);
      continue;
    }
    SplitByNormal(input.cloud, members, far, part);
    EmitPart(input, members, part, 0, out);
    EmitPart(input, members, part, 1, out);
  }
  return out;
}

// A point SOR flags is kept if at least this many others lie within kSurfaceRadiusVoxels
// voxels: half of the ~12 a full patch of voxel spacing holds within 2 voxels, more than a
// lone pixel's or a short streak's.
constexpr int kSurfaceNeighbours = 6;
constexpr double kSurfaceRadiusVoxels = 2.0;

// Statistical outlier removal (PCL's, on one batched kd-tree: point_neighbours.h), except
// for flagged points that lie on a surface patch.
OrientedPoints RemoveOutliers(const OrientedPoints& input, const PerceptionOptions& o) {
  const std::size_t n = input.cloud.size();
  if (o.outlier_neighbours <= 0 || n <= static_cast<std::size_t>(o.outlier_neighbours)) return input;
  Eigen::Matrix3Xf xyz(3, static_cast<Eigen::Index>(n));
  for (std::size_t i = 0; i < n; ++i) xyz.col(static_cast<Eigen::Index>(i)) = input.cloud[i].getVector3fMap();
  const internal::PointNeighbours neighbours(xyz);
  std::vector<std::uint8_t> keep =
      internal::StatisticalOutlierInliers(xyz, neighbours, o.outlier_neighbours, o.outlier_stddev);
  // SOR flags points whose mean distance to their k nearest is far above the rest's; on a
  // wall seen at a grazing angle the points form a strip a few voxels high, and its points
  // are flagged too. A flagged point with kSurfaceNeighbours points within
  // kSurfaceRadiusVoxels voxels lies on a surface patch, not off it, and stays. "Within":
  // a squared distance below the squared radius, as PCL's radiusSearch counts.
  const auto radius = static_cast<float>(kSurfaceRadiusVoxels * o.voxel_size);
  if (radius > 0.0f) {
    const auto squared_radius = static_cast<float>(static_cast<double>(radius) * static_cast<double>(radius));
    std::vector<Eigen::Index> flagged;
    for (std::size_t i = 0; i < n; ++i) {
      if (!keep[i]) flagged.push_back(static_cast<Eigen::Index>(i));
    }
    Eigen::Matrix3Xf queries(3, static_cast<Eigen::Index>(flagged.size()));
    for (std::size_t f = 0; f < flagged.size(); ++f) queries.col(static_cast<Eigen::Index>(f)) = xyz.col(flagged[f]);
    const std::vector<int> counts = neighbours.CountsWithin(queries, squared_radius);
    for (std::size_t f = 0; f < flagged.size(); ++f) {
      if (counts[f] > kSurfaceNeighbours) keep[static_cast<std::size_t>(flagged[f])] = 1;  // (itself counted)
    }
  }
  OrientedPoints out;
  const auto kept = static_cast<std::size_t>(std::count(keep.begin(), keep.end(), std::uint8_t{1}));
  out.cloud.reserve(kept);
  out.reliable.reserve(kept);
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) out.Add(input.cloud[i], input.reliable[i] != 0);
  }
  return out;
}

// A mean normal shorter than this has no direction: its samples had none (0, 0, 0).
constexpr float kMinMeanNormal = 1e-3f;
// A trusted voxel's samples agree: the mean of their unit normals is at least this long
// (about 60 degrees of spread).
constexpr float kMinNormalAgreement = 0.5f;
// A PCA normal shorter than this came from a degenerate neighbourhood: no direction.
constexpr double kMinPcaNormal = 1e-6;

// k-NN PCA normals (PCL NormalEstimation) for the points of `cloud` listed in `missing`,
// over the whole cloud.
void FillMissingNormals(CloudPN& cloud, const std::vector<int>& missing, int pca_neighbours) {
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

// Re-normalises averaged normals; a voxel is reliable if most of its samples were and its
// samples agree (|mean normal| >= kMinNormalAgreement). Voxels with no normal get a k-NN PCA
// normal over the output cloud (flagged unreliable), oriented by `orient(point, normal)`.
template <typename Orient>
SurfaceCloud FinishCloud(OrientedPoints& points, int pca_neighbours, const Eigen::Isometry3d& T_out_cloud,
                         Orient orient) {
  CloudPN& cloud = points.cloud;
  std::vector<int> missing;
  std::vector<std::uint8_t> reliable(cloud.size(), 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    auto& p = cloud[i];
    Eigen::Vector3f n(p.normal_x, p.normal_y, p.normal_z);
    const float norm = n.norm();
    if (!std::isfinite(norm) || norm < kMinMeanNormal) {
      missing.push_back(static_cast<int>(i));
      continue;
    }
    reliable[i] = (points.reliable[i] && norm >= kMinNormalAgreement) ? 1 : 0;
    n /= norm;
    p.normal_x = n.x();
    p.normal_y = n.y();
    p.normal_z = n.z();
  }
  if (!missing.empty() && cloud.size() >= 3) FillMissingNormals(cloud, missing, pca_neighbours);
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
    if (!n.allFinite() || n.norm() < kMinPcaNormal) continue;  // not even PCA gave a direction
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
// One function a stage, in the order PerceiveOrganized runs them; each stage's count goes
// to the stage log there. Everything stays in the sensor frame (sensor at the origin) until
// FinishCloud maps it into the output frame.

// An organized frame on its way through the chain, one entry per pixel.
struct OrganizedFrame {
  CloudXYZ cloud;                  // NaN where there is no reading, and (after the edge filter) at depth edges
  std::vector<std::uint8_t> keep;  // 1: the pixel is still a candidate for the workpiece

  [[nodiscard]] int width() const { return static_cast<int>(cloud.width); }
  [[nodiscard]] int height() const { return static_cast<int>(cloud.height); }
  [[nodiscard]] long long Kept() const { return std::count(keep.begin(), keep.end(), 1); }
};

// Edge / flying-pixel removal: a pixel whose range differs from a valid 8-neighbour by more
// than edge_jump_ratio * range lies on a depth discontinuity (mixed pixel, grazing surface).
// Local extremes over the 3 x 3 neighbourhood come from OpenCV's dilate and erode of the
// range image. Edge pixels leave the cloud altogether: they must not feed the normals
// either. Stage "edge_filter".
OrganizedFrame RemoveDepthEdges(CloudXYZ cloud, double edge_jump_ratio) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  const std::size_t n = cloud.size();
  cv::Mat range(h, w, CV_32F);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const auto& p = cloud[static_cast<std::size_t>(v) * w + u];
      range.at<float>(v, u) = Finite(p) ? p.getVector3fMap().norm() : 0.0f;
    }
  }
  std::vector<std::uint8_t> keep(n, 0);
  if (edge_jump_ratio > 0.0) {
    cv::Mat range_for_min = range.clone();
    range_for_min.setTo(std::numeric_limits<float>::max(), range == 0.0f);
    cv::Mat local_max;
    cv::Mat local_min;
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
    cv::dilate(range, local_max, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::erode(range_for_min, local_min, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
              cv::Scalar(std::numeric_limits<float>::max()));
    const auto ratio = static_cast<float>(edge_jump_ratio);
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
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) cloud[i].x = cloud[i].y = cloud[i].z = kNaN;
  }
  return OrganizedFrame{std::move(cloud), std::move(keep)};
}

// Drops the candidates outside the region of interest (output frame). Stage "roi".
void CropToRoi(OrganizedFrame& frame, const Eigen::Isometry3d& T_out_sensor, const PerceptionOptions& o) {
  for (std::size_t i = 0; i < frame.keep.size(); ++i) {
    if (frame.keep[i] && !InsideRoi(T_out_sensor * frame.cloud[i].getVector3fMap().cast<double>(), o)) {
      frame.keep[i] = 0;
    }
  }
}

std::vector<int> Candidates(const OrganizedFrame& frame) {
  std::vector<int> candidates;
  candidates.reserve(static_cast<std::size_t>(frame.Kept()));
  for (std::size_t i = 0; i < frame.keep.size(); ++i) {
    if (frame.keep[i]) candidates.push_back(static_cast<int>(i));
  }
  return candidates;
}

// The table among the candidates (RANSAC, normal toward the sensor), if the largest plane
// is one (IsTable). @throws InputError when no plane at all holds min_plane_fraction.
std::optional<TableSearch> FindOrganizedTable(const OrganizedFrame& frame, const std::vector<int>& candidates,
                                              const PerceptionOptions& o, const std::string& what) {
  std::string why;
  auto toward_sensor = [](Plane& p) {
    if (p.d < 0.0) {  // the sensor (origin) must be on the positive side
      p.n = -p.n;
      p.d = -p.d;
    }
  };
  const auto found = FindTable(frame.cloud, candidates, o, toward_sensor, &why);
  if (!found) {
    throw InputError(fmt::format("{}: no table plane found: {} (pass --no-table for a scene without one)", what, why));
  }
  std::string not_table;
  if (IsTable(frame.cloud, candidates, found->plane, found->fraction, o, not_table)) return found;
  spdlog::info("perceive: no table: the largest plane holds {:.1f}% of the points (a table holds at least {:.0f}%, "
               "or fills the frame's bottom rows seen from above) and {}; nothing is removed",
               100.0 * found->fraction, 100.0 * o.min_table_majority, not_table);
  return std::nullopt;
}

// The table in the output frame, for the result.
TablePlane TableInOutputFrame(const TableSearch& found, const Eigen::Isometry3d& T_out_sensor) {
  TablePlane info;
  info.normal = T_out_sensor.linear() * found.plane.n;
  info.offset = found.plane.d - info.normal.dot(T_out_sensor.translation());
  info.inliers = found.inliers;
  info.inlier_fraction = found.fraction;
  return info;
}

// Drops the candidates within plane_distance of the table or below it. Stage "table_removed".
void RemoveTable(OrganizedFrame& frame, const std::vector<int>& candidates, const Plane& table, double band) {
  for (int i : candidates) {
    if (table.Distance(frame.cloud[static_cast<std::size_t>(i)].getVector3fMap().cast<double>()) <= band) {
      frame.keep[static_cast<std::size_t>(i)] = 0;
    }
  }
}

// Connected components of the candidates on the pixel grid (PCL's organized segmentation):
// neighbours join when closer than cluster_tolerance * depth^2. Components of at least
// min_cluster_points, summarised in the output frame.
std::vector<Cluster> OrganizedClusters(OrganizedFrame& frame, const std::optional<Plane>& table,
                                       const Eigen::Isometry3d& T_out_sensor, const PerceptionOptions& o) {
  // The segmentation joins finite pixels: the pixels no longer kept become NaN in place (no
  // later stage reads them), instead of in a copy of the frame.
  for (std::size_t i = 0; i < frame.keep.size(); ++i) {
    if (!frame.keep[i]) frame.cloud[i].x = frame.cloud[i].y = frame.cloud[i].z = kNaN;
  }
  const std::shared_ptr<const CloudXYZ> segment_input(&frame.cloud, [](const CloudXYZ*) {});  // not owned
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
    Summarize(frame.cloud, table, T_out_sensor, c);
    clusters.push_back(std::move(c));
  }
  return clusters;
}

// With the edge filter off, dropouts are still filled only between neighbours this close
// (relative range spread): the edge filter's default.
constexpr float kFillJumpRatioWithoutEdgeFilter = 0.02f;

// A rectangle of pixels [u0, u1] x [v0, v1], inclusive.
struct PixelBox {
  int u0, v0, u1, v1;
  [[nodiscard]] int width() const { return u1 - u0 + 1; }
  [[nodiscard]] int height() const { return v1 - v0 + 1; }
};

// The pixels beyond a window's full width (2 half windows) the normals' box extends past
// the workpiece: room for the one-sided windows and the refit at folds, which reach a few
// pixels past the centred window.
constexpr int kNormalBoxMarginPx = 2;

// The bounding box of `pixels` in a w x h frame, widened by `margin` and clipped to it.
PixelBox BoundingBox(const std::vector<int>& pixels, int w, int h, int margin) {
  PixelBox box{w, h, -1, -1};
  for (int i : pixels) {
    box.u0 = std::min(box.u0, i % w);
    box.u1 = std::max(box.u1, i % w);
    box.v0 = std::min(box.v0, i / w);
    box.v1 = std::max(box.v1, i / w);
  }
  return PixelBox{std::max(0, box.u0 - margin), std::max(0, box.v0 - margin), std::min(w - 1, box.u1 + margin),
                  std::min(h - 1, box.v1 + margin)};
}

// The workpiece's pixels inside `box` (NaN elsewhere), 3 x (box pixels), row-major, with
// isolated single-pixel dropouts filled: a pixel whose four 4-neighbours are valid and
// within the edge ratio of each other gets their mean, so the normal windows are not cut
// there. Filled pixels serve the normals only; they are never output. (By hand: a
// 4-neighbour test on the grid, nothing PCL or OpenCV offers directly.) Only the box, not
// the frame: a pixel with four workpiece neighbours lies inside the workpiece's bounding
// box, and two frames of floats cost more to allocate and first touch than the filling.
Eigen::Matrix3Xf WorkpieceWindowWithDropoutsFilled(const CloudXYZ& cloud, const std::vector<int>& chosen,
                                                   const PixelBox& box, const PerceptionOptions& o) {
  const int w = static_cast<int>(cloud.width);
  const int bw = box.width();
  const int bh = box.height();
  Eigen::Matrix3Xf workpiece = Eigen::Matrix3Xf::Constant(3, static_cast<Eigen::Index>(bw) * bh, kNaN);
  for (int i : chosen) {
    workpiece.col(static_cast<Eigen::Index>(i / w - box.v0) * bw + (i % w - box.u0)) =
        cloud[static_cast<std::size_t>(i)].getVector3fMap();
  }
  Eigen::Matrix3Xf filled = workpiece;
  long long filled_count = 0;
  const float fill_ratio = o.edge_jump_ratio > 0.0 ? static_cast<float>(o.edge_jump_ratio) : kFillJumpRatioWithoutEdgeFilter;
  for (int v = 1; v + 1 < bh; ++v) {
    for (int u = 1; u + 1 < bw; ++u) {
      const Eigen::Index k = static_cast<Eigen::Index>(v) * bw + u;
      if (workpiece.col(k).allFinite()) continue;
      const Eigen::Index nb[4] = {k - 1, k + 1, k - bw, k + bw};
      float lo = std::numeric_limits<float>::max();
      float hi = 0.0f;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      bool ok = true;
      for (Eigen::Index j : nb) {
        if (!workpiece.col(j).allFinite()) {
          ok = false;
          break;
        }
        const float r = workpiece.col(j).norm();
        lo = std::min(lo, r);
        hi = std::max(hi, r);
        sum += workpiece.col(j);
      }
      if (!ok || hi - lo > fill_ratio * lo) continue;
      filled.col(k) = sum / 4.0f;
      ++filled_count;
    }
  }
  spdlog::debug("perceive: filled {} isolated dropouts for the normals", filled_count);
  return filled;
}

// The finite pixels of a bw x bh window (`inside`: 1 where finite) eroded `steps` times in
// the 4-neighbourhood, the window's border counting as outside.
std::vector<std::uint8_t> Erode(std::vector<std::uint8_t> inside, int bw, int bh, int steps) {
  for (int step = 0; step < steps; ++step) {
    std::vector<std::uint8_t> eroded(inside.size(), 0);
    for (int v = 1; v + 1 < bh; ++v) {
      for (int u = 1; u + 1 < bw; ++u) {
        const std::size_t k = static_cast<std::size_t>(v) * bw + u;
        eroded[k] = inside[k] && inside[k - 1] && inside[k + 1] && inside[k - bw] && inside[k + bw];
      }
    }
    inside.swap(eroded);
  }
  return inside;
}

// Per pixel of the workpiece's box (PixelBox; every workpiece pixel lies inside it): the
// normal (toward the sensor) and its window's surface variation, NaN where there is none,
// and whether the pixel is left out of the output. At(i) maps a frame pixel to its column.
struct FrameNormals {
  PixelBox box;
  int frame_width;
  Eigen::Matrix3Xf normals;             // 3 x box pixels
  Eigen::VectorXf variation;            // box pixels
  std::vector<std::uint8_t> not_output;  // box pixels

  [[nodiscard]] Eigen::Index At(int i) const {
    return static_cast<Eigen::Index>(i / frame_width - box.v0) * box.width() + (i % frame_width - box.u0);
  }
};

// Normals on the workpiece's pixels of the organized `cloud` (NaN elsewhere, isolated
// dropouts filled: WorkpieceWindowWithDropoutsFilled), before anything
// breaks its organisation: windows at the workpiece's rim use its own pixels alone (the
// summed-area tables count finite points only) instead of blending in the table; at its
// folds (top to side wall) a one-sided window replaces the centred one
// (organized_normals.h). The estimator runs on the workpiece's bounding box in the image
// (plus a margin wider than the window), an organized sub-frame: everything outside is NaN
// anyway, at a fraction of the cost of the whole frame. Pixels not output: at a crease (no
// normal there) or on the rim, within rim_px 4-steps of the workpiece's silhouette (the
// box's border included): their windows are half empty, so their normals are the least
// certain, and a time-of-flight pixel there mixes the workpiece with what lies behind it.
// They still count in their neighbours' windows. Stage "normals".
FrameNormals EstimateWorkpieceNormals(const CloudXYZ& cloud, const std::vector<int>& chosen,
                                      const PerceptionOptions& o) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  const PixelBox box = BoundingBox(chosen, w, h, static_cast<int>(std::ceil(o.normal_smoothing_px)) + kNormalBoxMarginPx);
  const int bw = box.width();
  const int bh = box.height();
  const Eigen::Matrix3Xf window = WorkpieceWindowWithDropoutsFilled(cloud, chosen, box, o);
  internal::OrganizedNormalOptions normal_options;
  normal_options.half_window = std::max(1, static_cast<int>(o.normal_smoothing_px / 2.0));
  internal::OrganizedNormals window_normals = internal::EstimateOrganizedNormals(window, bw, bh, normal_options);
  std::vector<std::uint8_t> inside(static_cast<std::size_t>(window.cols()), 0);
  for (Eigen::Index k = 0; k < window.cols(); ++k) inside[static_cast<std::size_t>(k)] = window.col(k).allFinite() ? 1 : 0;
  inside = Erode(std::move(inside), bw, bh, o.rim_px);
  for (std::size_t k = 0; k < inside.size(); ++k) inside[k] = !inside[k] || window_normals.at_crease[k];
  return FrameNormals{box, w, std::move(window_normals.normals), std::move(window_normals.variation), std::move(inside)};
}

// A finite estimator normal has unit length; anything much shorter is no normal.
constexpr float kMinEstimatedNormal = 0.5f;

// The workpiece's output pixels as points with normals, each trusted when its normal is
// within max_view_angle_deg of the view ray and its window's surface variation at most
// max_surface_variation. Pixels without a normal get (0, 0, 0), untrusted. Stage
// "rim_and_creases".
OrientedPoints WorkpiecePoints(const CloudXYZ& cloud, const std::vector<int>& chosen, const FrameNormals& normals,
                               const PerceptionOptions& o) {
  const double cos_view = std::cos(o.max_view_angle_deg * M_PI / 180.0);
  const auto max_variation = static_cast<float>(o.max_surface_variation);
  OrientedPoints points;
  points.cloud.reserve(chosen.size());
  for (int i : chosen) {
    const Eigen::Index k = normals.At(i);
    if (normals.not_output[static_cast<std::size_t>(k)]) continue;
    const auto& p = cloud[static_cast<std::size_t>(i)];
    pcl::PointNormal q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    const Eigen::Vector3f normal = normals.normals.col(k);
    bool trusted = false;
    if (normal.allFinite() && normal.norm() > kMinEstimatedNormal) {
      // EstimateOrganizedNormals has already turned the normal toward the sensor.
      const float c = normal.normalized().dot(-p.getVector3fMap().normalized());
      q.normal_x = normal.x();
      q.normal_y = normal.y();
      q.normal_z = normal.z();
      trusted = c >= cos_view && normals.variation[k] <= max_variation;
    } else {
      q.normal_x = q.normal_y = q.normal_z = 0.0f;
    }
    q.curvature = 0.0f;
    points.Add(q, trusted);
  }
  return points;
}

// `cloud`: organized, sensor frame (sensor at the origin), NaN where there is no reading.
// `T_out_sensor`: maps sensor-frame points into the output frame (base frame for captures).
void PerceiveOrganized(CloudXYZ cloud, const Eigen::Isometry3d& T_out_sensor, const PerceptionOptions& o,
                       const std::string& what, PerceptionResult& result, internal::StageRecorder& rec) {
  OrganizedFrame frame = RemoveDepthEdges(std::move(cloud), o.edge_jump_ratio);
  rec("edge_filter", frame.Kept());
  if (o.roi_min) {
    CropToRoi(frame, T_out_sensor, o);
    rec("roi", frame.Kept());
  }
  const std::vector<int> candidates = Candidates(frame);
  if (candidates.empty()) {
    throw InputError(fmt::format("{}: no valid point is left after the edge filter and the region of interest", what));
  }
  std::optional<Plane> table;
  const std::optional<TableSearch> found = o.remove_table ? FindOrganizedTable(frame, candidates, o, what) : std::nullopt;
  if (found) {
    table = found->plane;
    result.table = TableInOutputFrame(*found, T_out_sensor);
    spdlog::info("perceive: table plane holds {:.1f}% of the points", 100.0 * found->fraction);
    RemoveTable(frame, candidates, *table, o.plane_distance);
    rec("table_removed", frame.Kept());
  }
  std::vector<Cluster> clusters = OrganizedClusters(frame, table, T_out_sensor, o);
  if (clusters.empty()) {
    throw InputError(fmt::format("{}: no cluster of at least {} points {}", what, o.min_cluster_points,
                                 table ? "above the table" : "in the frame"));
  }
  std::optional<Eigen::Vector3d> seed_sensor;
  if (o.seed) seed_sensor = T_out_sensor.inverse() * *o.seed;
  const int selected = SelectCluster(clusters, frame.cloud, seed_sensor);
  CopyClusters(clusters, selected, result);
  const auto& chosen = clusters[static_cast<std::size_t>(selected)].indices;
  spdlog::info("perceive: {} clusters, workpiece = cluster {}", clusters.size(), selected);
  rec("workpiece_cluster", static_cast<long long>(chosen.size()));

  const FrameNormals normals = EstimateWorkpieceNormals(frame.cloud, chosen, o);
  long long with_normal = 0;
  for (int i : chosen) with_normal += std::isfinite(normals.normals(0, normals.At(i)));
  rec("normals", with_normal);
  OrientedPoints points = WorkpiecePoints(frame.cloud, chosen, normals, o);
  rec("rim_and_creases", static_cast<long long>(points.cloud.size()));
  const OrientedPoints voxels = VoxelizeByFace(points, o.voxel_size);
  rec("voxel_grid", static_cast<long long>(voxels.cloud.size()));
  OrientedPoints inliers = RemoveOutliers(voxels, o);
  rec("outlier_filter", static_cast<long long>(inliers.cloud.size()));
  result.cloud = FinishCloud(inliers, o.normal_neighbours, T_out_sensor,
                             [](const Eigen::Vector3d& x, const Eigen::Vector3d& nrm) -> Eigen::Vector3d {
                               return nrm.dot(-x) < 0.0 ? Eigen::Vector3d(-nrm) : nrm;
                             });
  rec("output", result.cloud.size());
  if (result.cloud.size() == 0) throw InputError(fmt::format("{}: every point of the workpiece was filtered out", what));
}

// ---------------------------------------------------------------- unorganized chain

// The finite points of an unorganized cloud, as floats. Stage "input_finite".
std::shared_ptr<CloudXYZ> FinitePoints(const SurfaceCloud& input) {
  auto cloud = std::make_shared<CloudXYZ>();
  cloud->reserve(static_cast<std::size_t>(input.size()));
  for (Eigen::Index i = 0; i < input.size(); ++i) {
    const Eigen::Vector3d p = input.points.col(i);
    if (p.allFinite()) cloud->push_back(pcl::PointXYZ(p.cast<float>().x(), p.cast<float>().y(), p.cast<float>().z()));
  }
  return cloud;
}

// The table of an unorganized cloud. Objects stand on the table: its normal points to the
// side holding most off-plane points, or toward the viewpoint when one is given.
// @throws InputError when no plane holds min_plane_fraction of the candidates.
TableSearch FindUnorganizedTable(const CloudXYZ& cloud, const std::vector<int>& candidates, const PerceptionOptions& o) {
  auto orient_up = [&](Plane& p) {
    if (o.viewpoint) {
      if (p.Distance(*o.viewpoint) < 0.0) p = Plane{-p.n, -p.d};
      return;
    }
    long long above = 0;
    long long below = 0;
    for (int i : candidates) {
      const double dist = p.Distance(cloud[static_cast<std::size_t>(i)].getVector3fMap().cast<double>());
      if (dist > o.plane_distance) ++above;
      if (dist < -o.plane_distance) ++below;
    }
    if (below > above) p = Plane{-p.n, -p.d};
  };
  std::string why;
  const auto found = FindTable(cloud, candidates, o, orient_up, &why);
  if (!found) throw InputError(fmt::format("cloud: no table plane found: {} (pass --no-table for a cloud without one)", why));
  return *found;
}

// The candidates farther than `band` above the table. Stage "table_removed".
std::vector<int> AboveTable(const CloudXYZ& cloud, const std::vector<int>& candidates, const Plane& table, double band) {
  std::vector<int> above;
  for (int i : candidates) {
    if (table.Distance(cloud[static_cast<std::size_t>(i)].getVector3fMap().cast<double>()) > band) above.push_back(i);
  }
  return above;
}

// Euclidean clusters of the candidates (PCL's kd-tree EuclideanClusterExtraction) of at
// least min_cluster_points, summarised.
std::vector<Cluster> EuclideanClusters(const std::shared_ptr<CloudXYZ>& cloud, const std::vector<int>& candidates,
                                       const std::optional<Plane>& table, const PerceptionOptions& o) {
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
  return clusters;
}

// k-NN PCA normals (PCL NormalEstimation) at the voxel centres over the full-density
// cluster `surface`, each trusted when its surface variation is at most max_surface_variation.
OrientedPoints PcaNormalsAtVoxels(const CloudPN& surface_points, CloudPN voxels, const PerceptionOptions& o) {
  auto surface = std::make_shared<CloudXYZ>();
  for (const auto& p : surface_points) surface->push_back(pcl::PointXYZ(p.x, p.y, p.z));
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
  OrientedPoints out{std::move(voxels), {}};
  out.reliable.resize(out.cloud.size());
  for (std::size_t i = 0; i < out.cloud.size(); ++i) {
    auto& p = out.cloud[i];
    p.normal_x = normals[i].normal_x;
    p.normal_y = normals[i].normal_y;
    p.normal_z = normals[i].normal_z;
    out.reliable[i] = (std::isfinite(normals[i].curvature) && normals[i].curvature <= o.max_surface_variation) ? 1 : 0;
  }
  return out;
}

// The cluster's foot: its centroid dropped onto the table (the centroid without one).
Eigen::Vector3d ClusterFoot(const CloudPN& points, const std::optional<Plane>& table) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : points) centroid += p.getVector3fMap().cast<double>();
  centroid /= std::max<double>(1.0, static_cast<double>(points.size()));
  return table ? Eigen::Vector3d(centroid - table->Distance(centroid) * table->n) : centroid;
}

PerceptionResult PerceiveUnorganized(const SurfaceCloud& input, const PerceptionOptions& o) {
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  const std::shared_ptr<CloudXYZ> cloud = FinitePoints(input);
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
    const TableSearch found = FindUnorganizedTable(*cloud, candidates, o);
    table = found.plane;
    result.table = TablePlane{found.plane.n, found.plane.d, found.inliers, found.fraction};
    spdlog::info("perceive: table plane holds {:.1f}% of the points", 100.0 * found.fraction);
    candidates = AboveTable(*cloud, candidates, *table, o.plane_distance);
    rec("table_removed", static_cast<long long>(candidates.size()));
  }
  std::vector<Cluster> clusters = EuclideanClusters(cloud, candidates, table, o);
  if (clusters.empty()) {
    throw InputError(fmt::format("cloud: no cluster of at least {} points {}", o.min_cluster_points,
                                 table ? "above the table" : "in the cloud"));
  }
  const int selected = SelectCluster(clusters, *cloud, o.seed);
  CopyClusters(clusters, selected, result);
  const auto& chosen = clusters[static_cast<std::size_t>(selected)];
  spdlog::info("perceive: {} clusters, workpiece = cluster {}", clusters.size(), selected);
  rec("workpiece_cluster", static_cast<long long>(chosen.indices.size()));

  OrientedPoints points;
  for (int i : chosen.indices) {
    pcl::PointNormal q;
    q.getVector3fMap() = (*cloud)[static_cast<std::size_t>(i)].getVector3fMap();
    q.normal_x = q.normal_y = q.normal_z = q.curvature = 0.0f;
    points.Add(q, false);
  }
  const auto kept = std::make_shared<CloudPN>(RemoveOutliers(points, o).cloud);
  rec("outlier_filter", static_cast<long long>(kept->size()));
  CloudPN voxels = Voxelize(kept, o.voxel_size);
  rec("voxel_grid", static_cast<long long>(voxels.size()));
  OrientedPoints oriented = PcaNormalsAtVoxels(*kept, std::move(voxels), o);
  // Outward: toward the viewpoint when given; on a table, away from the cluster's foot,
  // which points along the table normal on top faces and outward on the sides; with
  // neither, away from the cluster's centroid.
  const Eigen::Vector3d foot = ClusterFoot(*kept, table);
  const std::optional<Eigen::Vector3d> viewpoint = o.viewpoint;
  result.cloud = FinishCloud(oriented, o.normal_neighbours, Eigen::Isometry3d::Identity(),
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
  if (!capture.views.empty()) return PerceiveViews(capture, options);
  options.Validate();
  const std::string what = capture.folder.empty() ? std::string("capture") : "capture " + capture.folder.string();
  if (capture.frames.empty()) throw InputError(fmt::format("{}: has no depth frame", what));
  for (const DepthImage& frame : capture.frames) ValidateDepthAgainstCamera(frame, capture.camera, capture.folder);
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();
  if (capture.T_base_camera) {
    T_base_camera = *capture.T_base_camera;
  } else {
    spdlog::warn("perceive: {} has no extrinsics.json: using T_base_camera = identity (output in the camera frame)",
                 what);
  }
  PerceptionResult result;
  internal::StageRecorder rec(result.stages);
  const DepthImage& first = capture.frames.front();
  CloudXYZ cloud(static_cast<std::uint32_t>(first.width), static_cast<std::uint32_t>(first.height));
  cloud.is_dense = false;
  // Straight into the cloud's floats: a frame of doubles in between cost more (allocating
  // and first touching 5 MB) than the back-projection.
  static_assert(sizeof(pcl::PointXYZ) == 4 * sizeof(float));
  long long valid = 0;
  if (capture.frames.size() == 1) {
    valid = BackProjectDepthInto(first, capture.camera, cloud[0].data, 4);
  } else {
    FusedDepth fused = FuseDepthFrames(capture.frames, capture.camera, options.fusion, what);
    rec("depth_fused", fused.stats.pixels);
    spdlog::info("perceive: fused {} frames ({} dropped as moved), {} pixels, median spread {:.2f} mm, median sigma "
                 "{:.2f} mm; left out {} sparse and {} spread pixels, {} readings rejected",
                 fused.stats.frames, fused.stats.rejected_frames.size(), fused.stats.pixels,
                 fused.stats.median_spread_m * 1e3, fused.stats.median_sigma_m * 1e3, fused.stats.left_out_sparse,
                 fused.stats.left_out_spread, fused.stats.readings_rejected);
    valid = BackProjectDepthInto(fused.depth, capture.camera, cloud[0].data, 4);
    result.depth = std::move(fused.depth);
    result.fusion = std::move(fused.stats);
  }
  rec("depth_valid", valid);
  if (valid == 0) {
    throw InputError(fmt::format("{}: {} has no valid reading (every pixel is 0)", what,
                                 capture.frames.size() == 1 ? "depth.png" : "the fused depth/"));
  }
  PerceiveOrganized(std::move(cloud), T_base_camera, options, what, result, rec);
  return result;
}

PerceptionResult PerceiveCloud(const SurfaceCloud& input, const PerceptionOptions& options) {
  options.Validate();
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
