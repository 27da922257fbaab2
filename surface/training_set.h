#pragma once
// The offset-augmented training set of the distance field (docs/method.md section 1):
// surface points labelled 0, copies moved +/-d along their outward normals labelled +/-d,
// and a far-field shell above the data labelled with its distance to the surface.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/geometry.h"
#include "surface/distance_field.h"

namespace glide {

struct TrainingOptions {
  std::vector<double> offsets = {0.01};                     // [m] d > 0: samples at x +/- d n labelled +/-d
  std::vector<double> shell_heights = {0.03, 0.06, 0.10};   // [m] far-field shell above the data; may be empty
  int max_surface_points = 1500;  // spatially even (voxel) subsample of the surface to at most this many
  int shell_stride = 3;           // every shell_stride-th training surface point seeds the shell
  int max_validation_points = 300;  // held-out surface points for validation
  double holdout_fraction = 0.15;   // used when the cloud has no points left over after subsampling
  double min_gradient_norm = 0.05;  // copied into the trusted region
  // Relabel offset samples that lie closer than d to another piece of the surface (a crease):
  // see BuildTrainingSet. Off: the paper's labels +/-d.
  bool consistent_offset_labels = false;
  std::uint64_t seed = 1;
};

struct TrainingSet {
  Eigen::Matrix3Xd x;   // 3 x S training positions [m]
  Eigen::VectorXd y;    // S labels (signed distance) [m]
  Eigen::Index surface_points = 0;  // how many of the S are surface points (label 0)
  Eigen::Index shell_points = 0;    // how many are far-field shell points (the last columns)
  Eigen::Index relabelled = 0;      // offset samples relabelled (consistent_offset_labels)
  // The training surface points' outward normals, 3 x surface_points; the surface point
  // each sample came from (its column in surface_normals), -1 for shell samples.
  Eigen::Matrix3Xd surface_normals;
  std::vector<Eigen::Index> source;

  // Held out (never trained on): surface points and their outward normals.
  Eigen::Matrix3Xd validation_points;   // 3 x V [m]
  Eigen::Matrix3Xd validation_normals;  // 3 x V unit
  std::vector<Eigen::Index> validation_indices;  // V: the column of each in the surface given to BuildTrainingSet
  TrustedRegion region;
  double spacing = 0.0;  // [m] voxel size of the subsample
};

/// Summary of a cloud's geometry, from local plane fits.
struct CloudScale {
  double extent = 0.0;       // [m] diagonal of the footprint (box in the plane of the data)
  double spacing = 0.0;      // [m] median distance to the nearest neighbour
  double noise = 0.0;        // [m] median RMS residual of local plane fits (point estimate of the noise)
  Eigen::Vector3d mean_normal = Eigen::Vector3d::UnitZ();
};

/// Checks a cloud for fitting: normals present, every number finite, at least `min_points`
/// reliable points, not all (nearly) identical. Returns the reliable points and normals
/// (normals re-normalised). `what` names the input in messages. @throws InputError.
SurfaceCloud ValidatedSurface(const SurfaceCloud& cloud, const std::string& what, int min_points = 20);

/// Extent, spacing and noise of a validated surface (points with normals).
CloudScale EstimateScale(const SurfaceCloud& surface, std::uint64_t seed = 1);

/// Builds the training set from a validated surface: per kept point p (normal n) p itself
/// (label 0) and p +/- d n (labels +/-d), then the shell. With consistent_offset_labels an
/// offset sample closer than d to a kept point whose normal differs from n by more than
/// 30 deg (the other side of a crease) is labelled with that distance instead.
/// @throws InputError on bad options.
TrainingSet BuildTrainingSet(const SurfaceCloud& surface, const TrainingOptions& options);

/// The oriented box of the data's footprint: axes = (two in-plane PCA axes, mean normal),
/// laterally the data's extent plus `margin`, along the normal from below the data by
/// `depth_below` to above its highest point by `height_above`.
TrustedRegion FootprintRegion(const SurfaceCloud& surface, double depth_below, double height_above, double margin,
                              double min_gradient_norm);

namespace internal {
/// Indices of a spatially even subsample: one point per voxel (the one nearest the voxel's
/// centre), voxel size grown until at most max_points remain. Returns the voxel size in `voxel`.
std::vector<Eigen::Index> VoxelSubsample(const Eigen::Matrix3Xd& points, int max_points, double& voxel);
}  // namespace internal

}  // namespace glide
