#pragma once
// Normals of an organized cloud by least-squares fits over pixel windows: planes, quadrics
// where the surface curves, one-sided windows at folds (docs/perception.md, "Normals").

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace glide::internal {

/// The estimator's window size and tuning. The defaults are those the pipeline runs with;
/// each value's reason is beside it.
struct OrganizedNormalOptions {
  int half_window = 5;  // [px] the windows are (2 half_window + 1)^2 pixels (at least 1)

  /// Ratio of the centred window's residual to the best one-sided window's above which the
  /// centred window is taken to straddle a fold. On a smooth surface both residuals are
  /// the same noise plus curvature terms (their ratio stays near 1; with 30+ samples per
  /// window its sampling spread is well under 2x); a window across a crease or a step has a
  /// residual that grows with the square of the window size instead.
  double fold_residual_ratio = 2.0;  // [-] > 1

  /// F statistic (3 and n - 6 degrees of freedom) above which a face counts as curved (its
  /// quadric, not its plane, bounds the pixels on it at a fold): its curvature terms explain
  /// far more than noise would (the 0.1 % point of F(3, 100) is about 5.7).
  double curvature_f = 10.0;  // [-] > 0

  /// Largest turn of a centred quadric's normal across half a window for the window to
  /// count as a smooth surface rather than a fold (40 degrees; the wave scene's strongest
  /// curvature, a 3 cm radius, turns the normal by about 25 degrees over a half window).
  double smooth_turn_rad = 0.7;  // [rad] in (0, pi]

  /// Pixels within this many rms residuals of the chosen one-sided fit are on its face.
  double inlier_sigmas = 2.0;  // [-] > 0

  /// A one-sided window at a fold whose plane turns from the pixel's face by more than this
  /// belongs to another face (the voxel grid splits voxels at the same angle).
  double other_face_turn_deg = 30.0;  // [deg] in (0, 90)

  /// The third-order correction's second differences span this many half windows each way
  /// (the fitted slopes a half window apart share half their pixels, so their differences are
  /// noisy; over two, a 3 cm radius crest's slope field is still close to a parabola).
  int third_order_spacing = 2;  // [half windows] >= 1

  /// The refit at a fold looks this many pixels beyond the window's half size: the face
  /// side of a window at a crease is short of pixels.
  int refit_margin_px = 2;  // [px] >= 0

  /// @throws std::invalid_argument naming the first field out of its range.
  void Validate() const;
};

/// What EstimateOrganizedNormals gives for a cloud of N = width * height pixels.
///   normals    3 x N  unit normals, pointing toward the sensor (the origin); NaN where none
///   variation  N      surface variation lambda0 / (lambda0 + lambda1 + lambda2) of the plane
///                     window the normal was chosen from; NaN where there is no normal
///   at_crease  N      1 where the pixel lies on a crease (and so has no normal), else 0
struct OrganizedNormals {
  Eigen::Matrix3Xf normals;
  Eigen::VectorXf variation;
  std::vector<std::uint8_t> at_crease;
};

/// For every finite pixel of `points` (3 x width * height, row-major pixels, sensor frame,
/// NaN where there is no reading), the normal of the surface at that pixel from the finite
/// pixels of a window:
/// - Smooth surface: the least-squares plane of the window centred on the pixel, shrunk
///   toward the tangent plane at the pixel of a quadric over the same window (positive-part
///   Stein factor: by how far the two slopes differ against how far noise alone would set
///   them apart). Both are fitted in inverse depth over the image plane (w = 1/z against
///   (x/z, y/z)), where a plane is exact and range noise is noise in w alone. A plane's
///   normal is that of its centroid, which is off the pixel where the window is clipped or
///   the sampling uneven; the quadric's is the pixel's but noisier. The slope is then
///   corrected for the surface's third derivatives, which a symmetric window's slope takes up
///   (second differences of the slope field over third_order_spacing half windows).
/// - Fold or step: the centred window's plane residual is more than fold_residual_ratio
///   times the smallest of 16 one-sided windows (shifted by half_window / 2 and by
///   half_window toward each of the 8 neighbour directions), and the centred quadric does
///   not explain it either: its residual is also above fold_residual_ratio times the
///   one-sided planes' (all in w), or its normal turns by more than smooth_turn_rad between
///   the pixel and the window's half width (a quadric fits a crease's V in part, by a turn
///   as sharp as the crease). The one-sided window with the smallest residual plus squared
///   distance of the pixel from its plane is the pixel's face; the best one-sided window
///   turned from it by more than other_face_turn_deg that fits about as cleanly (residual
///   within fold_residual_ratio of the face window's) is the other face. A pixel within
///   inlier_sigmas rms residuals of the other face's plane lies on the crease: it gets no
///   normal and is marked in `at_crease`. Otherwise the normal is refitted (plane shrunk
///   toward quadric, as above, in a metric frame at the pixel) over the pixels of the centred
///   window widened by refit_margin_px that lie within inlier_sigmas rms residuals of the
///   chosen window's fit (its quadric where the face curves, F statistic above curvature_f,
///   its plane otherwise) and not as close to the other face.
/// A window needs at least a quarter of its pixels finite. Pixels with no usable window get
/// NaN. Window sums come from summed-area tables, so each window costs O(1); only the refit
/// at folds visits its pixels.
/// @throws std::invalid_argument if points.cols() != width * height, a size is negative, or
///         an option is out of range.
OrganizedNormals EstimateOrganizedNormals(const Eigen::Matrix3Xf& points, int width, int height,
                                          const OrganizedNormalOptions& options);

}  // namespace glide::internal
