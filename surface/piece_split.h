#pragma once
// The split of a surface into the face and the wall sides it saw, for the pieced field of the
// auto preset (docs/method.md, "Pieced field"): a wall is a surface steeper than 60 deg
// against the face; the sides are told apart by the azimuth of their normals about the face
// direction. Geometry only; svr_fit.cc fits the pieces.

#include <Eigen/Core>
#include <vector>

#include "io/geometry.h"
#include "surface/distance_field.h"

namespace glide::internal {

// A side with fewer points is too small to fit its own SVR (held-out points, a sigma search):
// its points join the side it continues in azimuth, or go into no piece.
inline constexpr int kMinSidePoints = 30;
inline constexpr int kMinFacePoints = 100;

struct NormalSplit {
  std::vector<Eigen::Index> face;                // columns of the surface, ascending
  std::vector<std::vector<Eigen::Index>> sides;  // each in azimuth order
  Eigen::Matrix3Xd normals;     // 3 x N: the surface's, relabelled points given their face neighbours' normal
  Eigen::Index relabelled = 0;  // steep-normal points given to the face
  Eigen::Index dropped = 0;     // points of sides too small to fit, in no piece
};

/// Every point of `surface` (validated: unit normals) goes to the face (normal within 60 deg
/// of the mean normal), a side or (a side too small) nowhere. A steep-normal point lying on
/// the face (more face than steep neighbours within 6 mm, at least 5 of them, and within
/// 2 mm of their plane) is the face's, with their mean normal. Face and sides are empty
/// when the normals sum to zero.
NormalSplit SplitByNormals(const SurfaceCloud& surface);

/// Whether `split` has a face and a side big enough to fit.
bool Splittable(const NormalSplit& split);

/// The points each piece trains on: those of `split` not in `held_out` (columns of the
/// surface of `point_count` points); sides left with fewer than kMinSidePoints are dropped.
struct PieceTraining {
  std::vector<Eigen::Index> face;
  std::vector<std::vector<Eigen::Index>> sides;
  std::vector<std::size_t> side_of;  // the split.sides entry each of `sides` came from
};
PieceTraining TrainingPoints(const NormalSplit& split, const std::vector<Eigen::Index>& held_out,
                             Eigen::Index point_count);

/// The points `indices` of `surface` with `normals` (3 x N) in place of its own, reliability
/// kept, as an unorganised cloud.
SurfaceCloud Subcloud(const SurfaceCloud& surface, const Eigen::Matrix3Xd& normals,
                      const std::vector<Eigen::Index>& indices);

/// `box` grown (along its own axes) to hold `points` (3 x N), plus a margin of 5 mm (about two
/// point spacings of a depth frame) so that the edge points are inside the gate, not on its
/// boundary, where the face's field, extrapolated down the wall, would answer for them.
TrustedRegion Enclosing(TrustedRegion box, const Eigen::Matrix3Xd& points);

/// Whether a side and the face meet in a concave crease, where a max of their fields is
/// wrong. A convex crease puts each piece's data on the inside (Gamma <= 0) of the other:
/// concave when more than 25 % of one piece's points inside the other's trusted box lie more
/// than ConvexTolerance(noise) outside its field.
bool MeetConcavely(const DistanceField& side, const Eigen::Matrix3Xd& side_points, const DistanceField& face,
                   const Eigen::Matrix3Xd& face_points, double noise);

/// [m] How far outside another piece's field a point may lie at a convex crease: 3 noise
/// estimates [m], at least 1 mm.
double ConvexTolerance(double noise);

}  // namespace glide::internal
