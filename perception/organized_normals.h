#pragma once
// Normals of an organized cloud by least-squares plane fits over pixel windows, one-sided at
// folds (docs/perception.md, "Normals").

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace glide::internal {

struct OrganizedNormalOptions {
  int half_window = 5;  // [px] the windows are (2 half_window + 1)^2 pixels
};

/// For every finite pixel of `cloud` (organized, sensor frame, NaN where there is no
/// reading), the normal of the least-squares plane through the finite pixels of a window:
/// the window centred on the pixel, unless that window's plane residual is more than
/// kFoldResidualRatio times the smallest of 16 one-sided windows (shifted by half_window / 2
/// and by half_window toward each of the 8 neighbour directions), in which case
/// the centred window straddles a fold or a step: the one-sided window with the smallest
/// residual plus squared distance of the pixel from its plane is chosen, and the normal is refitted over the centred window's
/// pixels within kInlierSigmas of that plane (the pixel's own face, around the pixel).
/// A window needs at least a quarter of its pixels finite. Normals point toward the sensor
/// (the origin); `curvature` holds the chosen window's surface variation
/// lambda0 / (lambda0 + lambda1 + lambda2). Pixels with no usable window get NaN.
/// Sums come from PCL's IntegralImage2D, so each window costs O(1).
void EstimateOrganizedNormals(const pcl::PointCloud<pcl::PointXYZ>& cloud, const OrganizedNormalOptions& options,
                              pcl::PointCloud<pcl::Normal>& normals);

/// Ratio of the centred window's plane residual to the best one-sided window's above which
/// the centred window is taken to straddle a fold. On a smooth surface both residuals are
/// the same noise plus curvature terms (their ratio stays near 1; with 30+ samples per
/// window its sampling spread is well under 2x); a window across a crease or a step has a
/// residual that grows with the square of the window size instead.
inline constexpr double kFoldResidualRatio = 2.0;

/// Pixels within this many rms residuals of the chosen one-sided plane are on its face.
inline constexpr double kInlierSigmas = 3.0;

}  // namespace glide::internal
