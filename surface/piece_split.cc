// The split of a surface into the face and its wall sides.

#include "surface/piece_split.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

#include "surface/point_grid.h"

namespace glide::internal {
namespace {

constexpr double kFaceConeDeg = 60.0;  // [deg] a normal within this of the face direction is the face's
// A steep-normal point that lies on the face (a perceived normal bent near the crease, not a
// wall): more face than steep neighbours within kRelabelRadius, at least kRelabelMinNeighbours
// of them, and within kRelabelPlaneTolerance of their plane. The radius is about two point
// spacings of a depth frame (2.4-2.9 mm), the tolerance about twice its noise (1 mm).
constexpr double kRelabelRadius = 0.006;  // [m]
constexpr int kRelabelMinNeighbours = 5;
constexpr double kRelabelPlaneTolerance = 0.002;  // [m]
// Wall sides by the azimuth of their normals about the face direction: a new side after a gap
// of kSideGapDeg or once a side spans kSideSpanDeg (a block's sides are 90 deg apart; the
// perceived normals of one flat side spread over about +/-10 deg).
constexpr double kSideGapDeg = 20.0;
constexpr double kSideSpanDeg = 45.0;
// Convexity (MeetConcavely): the fraction of a piece's points, and the tolerance in noise
// estimates, at least kMinConvexTolerance.
constexpr double kConcaveFraction = 0.25;
constexpr double kConvexToleranceNoises = 3.0;
constexpr double kMinConvexTolerance = 0.001;  // [m]
constexpr double kGateMargin = 0.005;          // [m] see Enclosing

double Deg(double rad) { return rad * 180.0 / std::numbers::pi; }

// Gives to the face each steep point of `surface` that lies on it (see SplitByNormals).
void RelabelFacePoints(const SurfaceCloud& surface, const std::vector<bool>& is_face, std::vector<bool>& to_face,
                       NormalSplit& split) {
  const PointGrid grid(surface.points, kRelabelRadius);
  for (Eigen::Index i = 0; i < surface.size(); ++i) {
    if (is_face[static_cast<std::size_t>(i)]) continue;
    const Eigen::Vector3d p = surface.points.col(i);
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), normal_sum = Eigen::Vector3d::Zero();
    int face_neighbours = 0, steep_neighbours = 0;
    for (Eigen::Index j : grid.Within(p, kRelabelRadius)) {
      if (j == i) continue;
      if (is_face[static_cast<std::size_t>(j)]) {
        ++face_neighbours;
        centroid += surface.points.col(j);
        normal_sum += surface.normals.col(j);
      } else {
        ++steep_neighbours;
      }
    }
    if (face_neighbours < kRelabelMinNeighbours || face_neighbours <= steep_neighbours) continue;
    centroid /= face_neighbours;
    const Eigen::Vector3d plane_normal = normal_sum.normalized();
    if (std::abs(plane_normal.dot(p - centroid)) < kRelabelPlaneTolerance) {
      to_face[static_cast<std::size_t>(i)] = true;
      split.normals.col(i) = plane_normal;
      ++split.relabelled;
    }
  }
}

// Groups of azimuth-sorted (azimuth [deg], point) pairs in azimuth order, starting after the
// largest gap so that no side is cut at +/-180 deg; each group with whether it continues the
// one before it (split off by the span, not by a gap).
void AzimuthGroups(const std::vector<std::pair<double, Eigen::Index>>& azimuth,
                   std::vector<std::vector<Eigen::Index>>& groups, std::vector<bool>& continues) {
  std::size_t start = 0;
  double largest = -1.0;
  for (std::size_t k = 0; k < azimuth.size(); ++k) {
    const double gap =
        k == 0 ? azimuth[0].first + 360.0 - azimuth.back().first : azimuth[k].first - azimuth[k - 1].first;
    if (gap > largest) {
      largest = gap;
      start = k;
    }
  }
  double first = 0.0, previous = 0.0;
  const auto wrap = [](double d) { return d < 0.0 ? d + 360.0 : d; };
  for (std::size_t k = 0; k < azimuth.size(); ++k) {
    const auto& [a, i] = azimuth[(start + k) % azimuth.size()];
    const bool gap = k > 0 && wrap(a - previous) > kSideGapDeg;
    if (k == 0 || gap || wrap(a - first) > kSideSpanDeg) {
      groups.emplace_back();
      continues.push_back(k > 0 && !gap);
      first = a;
    }
    groups.back().push_back(i);
    previous = a;
  }
}

// The sides from the groups: a group too small to fit goes to the side it continues (or that
// continues it), the tail of a curved wall cut by the span; otherwise into no piece.
void MergeSmallGroups(std::vector<std::vector<Eigen::Index>> groups, const std::vector<bool>& continues,
                      NormalSplit& split) {
  const auto big = [](const std::vector<Eigen::Index>& g) { return static_cast<int>(g.size()) >= kMinSidePoints; };
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (big(groups[g])) continue;
    std::size_t into = groups.size();
    if (continues[g] && g > 0 && big(groups[g - 1])) {
      into = g - 1;
    } else if (g + 1 < groups.size() && continues[g + 1] && big(groups[g + 1])) {
      into = g + 1;
    }
    if (into < groups.size()) {
      groups[into].insert(groups[into].end(), groups[g].begin(), groups[g].end());
    } else {
      split.dropped += static_cast<Eigen::Index>(groups[g].size());
    }
    groups[g].clear();
  }
  for (auto& g : groups) {
    if (!g.empty()) split.sides.push_back(std::move(g));
  }
}

// Fraction of `points` inside `field`'s domain where the field is above `tolerance`.
double OutsideFraction(const DistanceField& field, const Eigen::Matrix3Xd& points, double tolerance) {
  Eigen::Index inside = 0, outside = 0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (!field.InDomain(points.col(i))) continue;
    ++inside;
    outside += field.Gamma(points.col(i)) > tolerance;
  }
  return inside == 0 ? 0.0 : static_cast<double>(outside) / static_cast<double>(inside);
}

}  // namespace

NormalSplit SplitByNormals(const SurfaceCloud& surface) {
  NormalSplit split;
  split.normals = surface.normals;
  const Eigen::Index n = surface.size();
  Eigen::Vector3d up = surface.normals.rowwise().sum();
  if (!(up.norm() > 0.0)) return split;
  up.normalize();
  const double cos_face = std::cos(kFaceConeDeg * std::numbers::pi / 180.0);
  std::vector<bool> is_face(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i)
    is_face[static_cast<std::size_t>(i)] = surface.normals.col(i).dot(up) >= cos_face;
  std::vector<bool> to_face = is_face;
  RelabelFacePoints(surface, is_face, to_face, split);
  const Eigen::Vector3d t1 = up.unitOrthogonal();
  const Eigen::Vector3d t2 = up.cross(t1);
  std::vector<std::pair<double, Eigen::Index>> azimuth;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (to_face[static_cast<std::size_t>(i)]) {
      split.face.push_back(i);
    } else {
      const Eigen::Vector3d m = split.normals.col(i);
      azimuth.emplace_back(Deg(std::atan2(m.dot(t2), m.dot(t1))), i);
    }
  }
  if (azimuth.empty()) return split;
  std::sort(azimuth.begin(), azimuth.end());
  std::vector<std::vector<Eigen::Index>> groups;
  std::vector<bool> continues;
  AzimuthGroups(azimuth, groups, continues);
  MergeSmallGroups(std::move(groups), continues, split);
  return split;
}

bool Splittable(const NormalSplit& split) {
  return static_cast<int>(split.face.size()) >= kMinFacePoints &&
         std::any_of(split.sides.begin(), split.sides.end(), [](const std::vector<Eigen::Index>& side) {
           return static_cast<int>(side.size()) >= kMinSidePoints;
         });
}

PieceTraining TrainingPoints(const NormalSplit& split, const std::vector<Eigen::Index>& held_out,
                             Eigen::Index point_count) {
  std::vector<bool> excluded(static_cast<std::size_t>(point_count), false);
  for (Eigen::Index i : held_out) excluded[static_cast<std::size_t>(i)] = true;
  const auto kept = [&](const std::vector<Eigen::Index>& indices) {
    std::vector<Eigen::Index> out;
    for (Eigen::Index i : indices) {
      if (!excluded[static_cast<std::size_t>(i)]) out.push_back(i);
    }
    return out;
  };
  PieceTraining t;
  for (std::size_t s = 0; s < split.sides.size(); ++s) {
    std::vector<Eigen::Index> side = kept(split.sides[s]);
    if (static_cast<int>(side.size()) < kMinSidePoints) continue;
    t.sides.push_back(std::move(side));
    t.side_of.push_back(s);
  }
  t.face = kept(split.face);
  return t;
}

SurfaceCloud Subcloud(const SurfaceCloud& surface, const Eigen::Matrix3Xd& normals,
                      const std::vector<Eigen::Index>& indices) {
  SurfaceCloud c;
  const auto m = static_cast<Eigen::Index>(indices.size());
  c.points.resize(3, m);
  c.normals.resize(3, m);
  c.reliable.resize(indices.size(), 1);
  for (Eigen::Index k = 0; k < m; ++k) {
    const Eigen::Index i = indices[static_cast<std::size_t>(k)];
    c.points.col(k) = surface.points.col(i);
    c.normals.col(k) = normals.col(i);
    if (!surface.reliable.empty())
      c.reliable[static_cast<std::size_t>(k)] = surface.reliable[static_cast<std::size_t>(i)];
  }
  c.width = static_cast<int>(m);
  c.height = 1;
  return c;
}

TrustedRegion Enclosing(TrustedRegion box, const Eigen::Matrix3Xd& points) {
  Eigen::Vector3d lo = -box.half_extent, hi = box.half_extent;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d local = box.R_base_box.transpose() * (points.col(i) - box.center);
    lo = lo.cwiseMin(local);
    hi = hi.cwiseMax(local);
  }
  box.center += box.R_base_box * (0.5 * (lo + hi));
  box.half_extent = 0.5 * (hi - lo) + Eigen::Vector3d::Constant(kGateMargin);
  return box;
}

double ConvexTolerance(double noise) { return std::max(kMinConvexTolerance, kConvexToleranceNoises * noise); }

bool MeetConcavely(const DistanceField& side, const Eigen::Matrix3Xd& side_points, const DistanceField& face,
                   const Eigen::Matrix3Xd& face_points, double noise) {
  const double tolerance = ConvexTolerance(noise);
  return OutsideFraction(side, face_points, tolerance) > kConcaveFraction ||
         OutsideFraction(face, side_points, tolerance) > kConcaveFraction;
}

}  // namespace glide::internal
