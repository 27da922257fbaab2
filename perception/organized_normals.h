#pragma once
// Normals of an organized cloud by least-squares fits over pixel windows: planes, quadrics
// where the surface curves, one-sided windows at folds (docs/perception.md, "Normals").

#include <cstdint>
#include <vector>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace glide::internal {

struct OrganizedNormalOptions {
  int half_window = 5;  // [px] the windows are (2 half_window + 1)^2 pixels
};

/// For every finite pixel of `cloud` (organized, sensor frame, NaN where there is no
/// reading), the normal of the surface at that pixel from the finite pixels of a window:
/// - Smooth surface: the least-squares plane of the window centred on the pixel, shrunk
///   toward the tangent plane at the pixel of a quadric over the same window (positive-part
///   Stein factor: by how far the two slopes differ against how far noise alone would set
///   them apart). Both are fitted in inverse depth over the image plane (w = 1/z against
///   (x/z, y/z)), where a plane is exact and range noise is noise in w alone. A plane's
///   normal is that of its centroid, which is off the pixel where the window is clipped or
///   the sampling uneven; the quadric's is the pixel's but noisier. The slope is then
///   corrected for the surface's third derivatives, which a symmetric window's slope takes up
///   (second differences of the slope field over kThirdOrderSpacing half windows).
/// - Fold or step: the centred window's plane residual is more than kFoldResidualRatio
///   times the smallest of 16 one-sided windows (shifted by half_window / 2 and by
///   half_window toward each of the 8 neighbour directions), and the centred quadric does
///   not explain it either: its residual is also above kFoldResidualRatio times the
///   one-sided planes' (all in w), or its normal turns by more than kSmoothTurnRad between
///   the pixel and the window's half width (a quadric fits a crease's V in part, by a turn
///   as sharp as the crease). The one-sided window with the smallest residual plus squared
///   distance of the pixel from its plane is the pixel's face; the best one-sided window
///   turned from it by more than kOtherFaceTurnDeg that fits about as cleanly (residual
///   within kFoldResidualRatio of the face window's) is the other face. A pixel within
///   kInlierSigmas rms residuals of the other face's plane lies on the crease: it gets no
///   normal and is marked in `at_crease`. Otherwise the normal is refitted (plane shrunk
///   toward quadric, as above, in a metric frame at the pixel) over the pixels of the centred
///   window widened by kRefitMarginPx that lie within kInlierSigmas rms residuals of the
///   chosen window's fit (its quadric where the face curves, F statistic above kCurvatureF,
///   its plane otherwise) and not as close to the other face.
/// A window needs at least a quarter of its pixels finite. Normals point toward the sensor
/// (the origin); `curvature` holds the chosen plane window's surface variation
/// lambda0 / (lambda0 + lambda1 + lambda2). Pixels with no usable window get NaN.
/// Window sums come from summed-area tables (PCL's IntegralImage2D for the planes, glide's
/// own for the inverse-depth moments), so each window costs O(1); only the refit at folds
/// visits its pixels.
void EstimateOrganizedNormals(const pcl::PointCloud<pcl::PointXYZ>& cloud, const OrganizedNormalOptions& options,
                              pcl::PointCloud<pcl::Normal>& normals, std::vector<std::uint8_t>* at_crease = nullptr);

/// Ratio of the centred window's residual to the best one-sided window's above which the
/// centred window is taken to straddle a fold. On a smooth surface both residuals are
/// the same noise plus curvature terms (their ratio stays near 1; with 30+ samples per
/// window its sampling spread is well under 2x); a window across a crease or a step has a
/// residual that grows with the square of the window size instead.
inline constexpr double kFoldResidualRatio = 2.0;

/// F statistic (3 and n - 6 degrees of freedom) above which a face counts as curved (its
/// quadric, not its plane, bounds the pixels on it at a fold): its curvature terms explain
/// far more than noise would (the 0.1 % point of F(3, 100) is about 5.7).
inline constexpr double kCurvatureF = 10.0;

/// Largest turn of a centred quadric's normal across half a window [rad] for the window to
/// count as a smooth surface rather than a fold (40 degrees; the wave scene's strongest
/// curvature, a 3 cm radius, turns the normal by about 25 degrees over a half window).
inline constexpr double kSmoothTurnRad = 0.7;

/// Pixels within this many rms residuals of the chosen one-sided fit are on its face.
inline constexpr double kInlierSigmas = 2.0;

/// A one-sided window at a fold whose plane turns from the pixel's face by more than this
/// [deg] belongs to another face (the voxel grid splits voxels at the same angle).
inline constexpr double kOtherFaceTurnDeg = 30.0;

/// The third-order correction's second differences span this many half windows each way
/// (the fitted slopes a half window apart share half their pixels, so their differences are
/// noisy; over two, a 3 cm radius crest's slope field is still close to a parabola).
inline constexpr int kThirdOrderSpacing = 2;

/// The refit at a fold looks this many pixels beyond the window's half size: the face
/// side of a window at a crease is short of pixels.
inline constexpr int kRefitMarginPx = 2;

}  // namespace glide::internal
