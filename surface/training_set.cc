// Training set of the distance field (docs/method.md section 1).

#include "surface/training_set.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <unordered_map>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "io/error.h"
#include "surface/point_grid.h"

namespace glide {
namespace {

// Sorted eigen-decomposition of the covariance of the columns of `p` (ascending eigenvalues).
Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> Covariance(const Eigen::Matrix3Xd& p, Eigen::Vector3d& mean) {
  mean = p.rowwise().mean();
  const Eigen::Matrix3Xd centred = p.colwise() - mean;
  const Eigen::Matrix3d cov = centred * centred.transpose() / static_cast<double>(std::max<Eigen::Index>(1, p.cols()));
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov);
}

Eigen::Vector3d MeanNormal(const SurfaceCloud& s) {
  const Eigen::Vector3d sum = s.normals.rowwise().sum();
  if (sum.norm() > 1e-6 * static_cast<double>(s.size())) return sum.normalized();
  // Normals cancel (a closed shape): fall back to the least-variance axis.
  Eigen::Vector3d mean;
  return Covariance(s.points, mean).eigenvectors().col(0);
}

// k nearest neighbours (excluding i itself) by brute force: called for a bounded sample of
// points only, so the cost stays O(sample * N).
void NearestNeighbours(const Eigen::Matrix3Xd& p, Eigen::Index i, int k, std::vector<std::pair<double, Eigen::Index>>& out) {
  out.clear();
  out.reserve(static_cast<std::size_t>(p.cols()));
  for (Eigen::Index j = 0; j < p.cols(); ++j) {
    if (j != i) out.emplace_back((p.col(j) - p.col(i)).squaredNorm(), j);
  }
  const auto kk = std::min<std::size_t>(static_cast<std::size_t>(k), out.size());
  std::partial_sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(kk), out.end());
  out.resize(kk);
}

}  // namespace

SurfaceCloud ValidatedSurface(const SurfaceCloud& cloud, const std::string& what, int min_points) {
  if (!cloud.has_normals()) {
    throw InputError(fmt::format("{}: the cloud has {} points but no normals; expected outward unit normals", what,
                                 cloud.size()));
  }
  const bool have_flags = !cloud.reliable.empty();
  if (have_flags && cloud.reliable.size() != static_cast<std::size_t>(cloud.size())) {
    throw InputError(fmt::format("{}: {} reliability flags for {} points", what, cloud.reliable.size(), cloud.size()));
  }
  SurfaceCloud out;
  out.points.resize(3, cloud.size());
  out.normals.resize(3, cloud.size());
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    if (have_flags && cloud.reliable[static_cast<std::size_t>(i)] == 0) continue;
    const Eigen::Vector3d p = cloud.points.col(i);
    const Eigen::Vector3d nrm = cloud.normals.col(i);
    if (!p.allFinite() || !nrm.allFinite()) {
      throw InputError(fmt::format("{}: point {} has a non-finite position or normal ({}, {}, {}); expected finite "
                                   "numbers",
                                   what, i, p.x(), p.y(), p.z()));
    }
    const double len = nrm.norm();
    if (!(len > 1e-9)) throw InputError(fmt::format("{}: point {} has a zero normal; expected a unit normal", what, i));
    out.points.col(n) = p;
    out.normals.col(n) = nrm / len;
    ++n;
  }
  out.points.conservativeResize(3, n);
  out.normals.conservativeResize(3, n);
  out.width = static_cast<int>(n);
  out.height = 1;
  if (n < min_points) {
    throw InputError(fmt::format("{}: {} usable points; expected at least {} to fit a distance field", what, n,
                                 min_points));
  }
  const Eigen::Vector3d lo = out.points.rowwise().minCoeff();
  const Eigen::Vector3d hi = out.points.rowwise().maxCoeff();
  if ((hi - lo).maxCoeff() < 1e-3) {
    throw InputError(fmt::format("{}: all {} points lie within 1 mm of each other (extent {:.3g} m); expected a "
                                 "surface patch",
                                 what, n, (hi - lo).maxCoeff()));
  }
  Eigen::Vector3d mean;
  const auto eig = Covariance(out.points, mean);
  if (std::sqrt(std::max(0.0, eig.eigenvalues()[1])) < 1e-4) {
    throw InputError(fmt::format("{}: the {} points lie on a line; expected a surface patch", what, n));
  }
  return out;
}

TrustedRegion FootprintRegion(const SurfaceCloud& surface, double depth_below, double height_above, double margin,
                              double min_gradient_norm) {
  const Eigen::Vector3d z = MeanNormal(surface);
  Eigen::Vector3d mean;
  const auto eig = Covariance(surface.points, mean);
  Eigen::Vector3d x = eig.eigenvectors().col(2);
  x = x - x.dot(z) * z;
  if (x.norm() < 1e-9) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R << x, y, z;
  const Eigen::Matrix3Xd local = R.transpose() * (surface.points.colwise() - mean);
  Eigen::Vector3d lo = local.rowwise().minCoeff();
  Eigen::Vector3d hi = local.rowwise().maxCoeff();
  lo.head<2>().array() -= margin;
  hi.head<2>().array() += margin;
  lo.z() -= depth_below;
  hi.z() += height_above;
  TrustedRegion region;
  region.R_base_box = R;
  region.center = mean + R * (0.5 * (lo + hi));
  region.half_extent = 0.5 * (hi - lo);
  region.min_gradient_norm = min_gradient_norm;
  return region;
}

CloudScale EstimateScale(const SurfaceCloud& surface, std::uint64_t seed) {
  CloudScale scale;
  scale.mean_normal = MeanNormal(surface);
  const TrustedRegion box = FootprintRegion(surface, 0.0, 0.0, 0.0, 0.0);
  scale.extent = 2.0 * box.half_extent.head<2>().norm();

  const Eigen::Index n = surface.size();
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  const std::size_t samples = std::min<std::size_t>(order.size(), 200);
  constexpr int kNeighbours = 15;
  std::vector<double> spacing, residual;
  std::vector<std::pair<double, Eigen::Index>> nn;
  for (std::size_t s = 0; s < samples; ++s) {
    const Eigen::Index i = order[s];
    NearestNeighbours(surface.points, i, kNeighbours, nn);
    if (nn.size() < 6) continue;
    spacing.push_back(std::sqrt(nn.front().first));
    Eigen::Matrix3Xd local(3, static_cast<Eigen::Index>(nn.size()) + 1);
    local.col(0) = surface.points.col(i);
    for (std::size_t j = 0; j < nn.size(); ++j) local.col(static_cast<Eigen::Index>(j) + 1) = surface.points.col(nn[j].second);
    Eigen::Vector3d mean;
    const double lambda_min = std::max(0.0, Covariance(local, mean).eigenvalues()[0]);
    const double k = static_cast<double>(local.cols());
    // A plane fit absorbs 3 degrees of freedom: unbias the RMS residual.
    residual.push_back(std::sqrt(lambda_min * k / (k - 3.0)));
  }
  auto median = [](std::vector<double>& v) {
    if (v.empty()) return 0.0;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  scale.spacing = median(spacing);
  scale.noise = median(residual);
  return scale;
}

namespace internal {

std::vector<Eigen::Index> VoxelSubsample(const Eigen::Matrix3Xd& points, int max_points, double& voxel) {
  const Eigen::Index n = points.cols();
  std::vector<Eigen::Index> all(static_cast<std::size_t>(n));
  std::iota(all.begin(), all.end(), 0);
  if (n <= max_points) {
    voxel = 0.0;
    return all;
  }
  const Eigen::Vector3d lo = points.rowwise().minCoeff();
  const Eigen::Vector3d ext = points.rowwise().maxCoeff() - lo;
  // Start from the spacing a square patch of this extent would need, then grow.
  voxel = std::max(1e-6, std::sqrt(ext.x() * ext.y() + ext.y() * ext.z() + ext.x() * ext.z()) /
                             std::sqrt(static_cast<double>(max_points)) * 0.7);
  for (int attempt = 0; attempt < 200; ++attempt) {
    std::unordered_map<std::uint64_t, std::pair<double, Eigen::Index>> cells;
    cells.reserve(static_cast<std::size_t>(max_points) * 2);
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d g = (points.col(i) - lo) / voxel;
      const Eigen::Vector3d c = g.array().floor();
      const auto key = (static_cast<std::uint64_t>(c.x()) << 42) ^ (static_cast<std::uint64_t>(c.y()) << 21) ^
                       static_cast<std::uint64_t>(c.z());
      const double d2 = (g - c - Eigen::Vector3d::Constant(0.5)).squaredNorm();
      auto [it, inserted] = cells.try_emplace(key, d2, i);
      if (!inserted && d2 < it->second.first) it->second = {d2, i};
    }
    if (static_cast<Eigen::Index>(cells.size()) <= max_points) {
      std::vector<Eigen::Index> kept;
      kept.reserve(cells.size());
      for (const auto& [key, value] : cells) kept.push_back(value.second);
      std::sort(kept.begin(), kept.end());
      return kept;
    }
    voxel *= 1.1;
  }
  throw Error("VoxelSubsample: could not reach the requested point count");
}

}  // namespace internal

namespace {

void CheckTrainingOptions(const TrainingOptions& options) {
  if (options.offsets.empty()) throw InputError("training options: expected at least one offset d > 0");
  for (double d : options.offsets) {
    if (!(std::isfinite(d) && d > 0.0 && d < 1.0)) {
      throw InputError(fmt::format("training options: offset {} m; expected 0 < d < 1 m", d));
    }
  }
  for (double h : options.shell_heights) {
    if (!(std::isfinite(h) && h > 0.0 && h < 1.0)) {
      throw InputError(fmt::format("training options: shell height {} m; expected 0 < h < 1 m", h));
    }
  }
  if (options.max_surface_points < 10) {
    throw InputError(fmt::format("training options: max surface points {}; expected at least 10",
                                 options.max_surface_points));
  }
  if (options.shell_stride < 1) throw InputError("training options: shell stride must be >= 1");
}

// The held-out points of a surface of n points whose subsample is `train`: the points left
// over, or (fewer than 20 left over) a random fraction of the subsample, taken out of `train`;
// shuffled and cut to options.max_validation_points.
std::vector<Eigen::Index> HoldOut(Eigen::Index n, std::vector<Eigen::Index>& train, const TrainingOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::vector<Eigen::Index> held;
  {
    std::vector<std::uint8_t> used(static_cast<std::size_t>(n), 0);
    for (Eigen::Index i : train) used[static_cast<std::size_t>(i)] = 1;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!used[static_cast<std::size_t>(i)]) held.push_back(i);
    }
  }
  if (static_cast<int>(held.size()) < 20) {
    // Nothing left over: hold out a random fraction of the subsample.
    held.clear();
    std::shuffle(train.begin(), train.end(), rng);
    const auto count = static_cast<std::size_t>(std::ceil(options.holdout_fraction * static_cast<double>(train.size())));
    held.assign(train.begin(), train.begin() + static_cast<std::ptrdiff_t>(count));
    train.erase(train.begin(), train.begin() + static_cast<std::ptrdiff_t>(count));
    std::sort(train.begin(), train.end());
  }
  std::shuffle(held.begin(), held.end(), rng);
  if (static_cast<int>(held.size()) > options.max_validation_points) {
    held.resize(static_cast<std::size_t>(options.max_validation_points));
  }
  return held;
}

// The surface samples of `set`: per training point p (normal n) p itself (label 0), then
// p + d n and p - d n (labels +d, -d) per offset d; set.x and set.y sized for the shell too.
// Returns the samples written.
Eigen::Index AddSurfaceSamples(const SurfaceCloud& surface, const std::vector<Eigen::Index>& train,
                               const TrainingOptions& options, TrainingSet& set) {
  const auto m = static_cast<Eigen::Index>(train.size());
  const auto offsets = static_cast<Eigen::Index>(options.offsets.size());
  const Eigen::Index shell_seeds = (m + options.shell_stride - 1) / options.shell_stride;
  const auto heights = static_cast<Eigen::Index>(options.shell_heights.size());
  set.surface_points = m;
  set.shell_points = shell_seeds * heights;
  const Eigen::Index total = m * (1 + 2 * offsets) + set.shell_points;
  set.x.resize(3, total);
  set.y.resize(total);
  set.source.assign(static_cast<std::size_t>(total), -1);
  set.surface_normals.resize(3, m);
  Eigen::Index k = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Vector3d p = surface.points.col(train[static_cast<std::size_t>(j)]);
    const Eigen::Vector3d nrm = surface.normals.col(train[static_cast<std::size_t>(j)]);
    set.surface_normals.col(j) = nrm;
    for (Eigen::Index o = 0; o < 1 + 2 * offsets; ++o) set.source[static_cast<std::size_t>(k + o)] = j;
    set.x.col(k) = p;
    set.y[k++] = 0.0;
    for (double d : options.offsets) {
      set.x.col(k) = p + d * nrm;
      set.y[k++] = d;
      set.x.col(k) = p - d * nrm;
      set.y[k++] = -d;
    }
  }
  return k;
}

// An offset sample x -/+ d n near a crease is closer than d to the other side of the crease
// (the inner offset of a point near a convex edge lies under the wall): the label -/+d is then
// wrong. Such a sample is relabelled with its distance to the nearest training surface point
// whose normal differs from its own point's by more than 30 deg (points of the same smooth
// piece are left out: with noise they lie a little closer than d and would bias every label
// toward 0). docs/method.md section 1. `train_points`: 3 x m, the training points. Only a
// point nearer than the sample's d can relabel it, so the search for the nearest looks no
// further than the largest offset (a PointGrid of that reach).
void RelabelNearCreases(const SurfaceCloud& surface, const std::vector<Eigen::Index>& train,
                        const Eigen::Matrix3Xd& train_points, const TrainingOptions& options, TrainingSet& set) {
  constexpr double kOtherPieceCos = 0.8660254037844387;  // cos 30 deg
  const auto m = static_cast<Eigen::Index>(train.size());
  const Eigen::Index per = 1 + 2 * static_cast<Eigen::Index>(options.offsets.size());
  const internal::PointGrid grid(train_points, *std::max_element(options.offsets.begin(), options.offsets.end()));
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Vector3d nrm = surface.normals.col(train[static_cast<std::size_t>(j)]);
    for (Eigen::Index o = 1; o < per; ++o) {
      const Eigen::Index idx = j * per + o;
      const Eigen::Vector3d q = set.x.col(idx);
      double r2 = std::numeric_limits<double>::infinity();
      for (Eigen::Index i : grid.Candidates(q)) {
        if (surface.normals.col(train[static_cast<std::size_t>(i)]).dot(nrm) >= kOtherPieceCos) continue;
        r2 = std::min(r2, (train_points.col(i) - q).squaredNorm());
      }
      if (r2 < set.y[idx] * set.y[idx]) {
        set.y[idx] = std::copysign(std::sqrt(r2), set.y[idx]);
        ++set.relabelled;
      }
    }
  }
}

// The first `k` samples of `set` (the surface and its offsets) and every input point, each
// with its surface point's normal: what the trusted box must span laterally (the subsample
// covers the data's footprint only to within a voxel, and the field is learned over all of it).
SurfaceCloud NearSamples(const SurfaceCloud& surface, const std::vector<Eigen::Index>& train, Eigen::Index offsets,
                         const TrainingSet& set, Eigen::Index k) {
  const Eigen::Index n = surface.size();
  SurfaceCloud near_samples;
  near_samples.points.resize(3, k + n);
  near_samples.points << set.x.leftCols(k), surface.points;
  near_samples.normals.resize(3, k + n);
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(train.size()); ++j) {
    near_samples.normals.middleCols(j * (1 + 2 * offsets), 1 + 2 * offsets).colwise() =
        Eigen::Vector3d(surface.normals.col(train[static_cast<std::size_t>(j)]));
  }
  near_samples.normals.rightCols(n) = surface.normals;
  return near_samples;
}

// Far-field shell from sample k on: label = distance to the nearest training surface point
// (<= h; less where the surface curves toward the sample). Returns the samples written in all.
Eigen::Index AddShell(const SurfaceCloud& surface, const std::vector<Eigen::Index>& train,
                      const Eigen::Matrix3Xd& train_points, const TrainingOptions& options, TrainingSet& set,
                      Eigen::Index k) {
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(train.size()); j += options.shell_stride) {
    const Eigen::Vector3d p = train_points.col(j);
    const Eigen::Vector3d nrm = surface.normals.col(train[static_cast<std::size_t>(j)]);
    for (double h : options.shell_heights) {
      const Eigen::Vector3d q = p + h * nrm;
      const double nearest = std::sqrt((train_points.colwise() - q).colwise().squaredNorm().minCoeff());
      set.x.col(k) = q;
      set.y[k++] = std::min(h, nearest);
    }
  }
  return k;
}

// The trusted box: axes and lateral extent from `near_samples`; along its normal axis from
// the surface's lowest point less the largest offset to its highest plus the highest shell.
TrustedRegion TrustedBox(const SurfaceCloud& surface, const SurfaceCloud& near_samples, const TrainingOptions& options) {
  const double max_offset = *std::max_element(options.offsets.begin(), options.offsets.end());
  const double top = options.shell_heights.empty()
                         ? max_offset
                         : *std::max_element(options.shell_heights.begin(), options.shell_heights.end());
  TrustedRegion lateral = FootprintRegion(near_samples, 0.0, 0.0, 0.0, options.min_gradient_norm);
  const Eigen::Vector3d z = lateral.R_base_box.col(2);
  const Eigen::RowVectorXd heights_along = z.transpose() * surface.points;
  const double z_lo = heights_along.minCoeff() - max_offset;
  const double z_hi = heights_along.maxCoeff() + top;
  const double c_z = z.dot(lateral.center);
  lateral.center += z * (0.5 * (z_lo + z_hi) - c_z);
  lateral.half_extent.z() = 0.5 * (z_hi - z_lo);
  return lateral;
}

}  // namespace

TrainingSet BuildTrainingSet(const SurfaceCloud& surface, const TrainingOptions& options) {
  if (!surface.has_normals()) throw InputError("BuildTrainingSet: the surface has no normals");
  CheckTrainingOptions(options);
  TrainingSet set;
  std::vector<Eigen::Index> train = internal::VoxelSubsample(surface.points, options.max_surface_points, set.spacing);
  const std::vector<Eigen::Index> held = HoldOut(surface.size(), train, options);
  const auto m = static_cast<Eigen::Index>(train.size());
  const auto offsets = static_cast<Eigen::Index>(options.offsets.size());
  Eigen::Matrix3Xd train_points(3, m);
  for (Eigen::Index j = 0; j < m; ++j) train_points.col(j) = surface.points.col(train[static_cast<std::size_t>(j)]);
  Eigen::Index k = AddSurfaceSamples(surface, train, options, set);
  if (options.consistent_offset_labels) RelabelNearCreases(surface, train, train_points, options, set);
  const SurfaceCloud near_samples = NearSamples(surface, train, offsets, set, k);
  k = AddShell(surface, train, train_points, options, set, k);
  set.x.conservativeResize(3, k);
  set.y.conservativeResize(k);
  set.source.resize(static_cast<std::size_t>(k));
  set.region = TrustedBox(surface, near_samples, options);

  set.validation_points.resize(3, static_cast<Eigen::Index>(held.size()));
  set.validation_normals.resize(3, static_cast<Eigen::Index>(held.size()));
  set.validation_indices.assign(held.begin(), held.end());
  for (std::size_t j = 0; j < held.size(); ++j) {
    set.validation_points.col(static_cast<Eigen::Index>(j)) = surface.points.col(held[j]);
    set.validation_normals.col(static_cast<Eigen::Index>(j)) = surface.normals.col(held[j]);
  }
  return set;
}

}  // namespace glide
