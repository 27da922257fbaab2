// Organized normals: least-squares planes over pixel windows shrunk toward quadrics where
// the surface curves, a third-order correction, one-sided windows at folds.

#include "perception/organized_normals.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/Geometry>
#include <fmt/format.h>
#include <pcl/common/eigen.h>
#include <pcl/features/integral_image2D.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace glide::internal {
namespace {

struct WindowFit {
  bool ok = false;
  double residual = std::numeric_limits<double>::infinity();  // lambda0: mean squared distance to the plane [m^2]
  double variation = 0.0;                                      // lambda0 / trace
  double offset2 = 0.0;  // squared distance of the pixel itself from the plane [m^2]
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();  // centroid of the window's pixels [m]
};

// Covariance of `count` points from their mean and the sum of their outer products.
Eigen::Matrix3f Covariance(const Eigen::Vector3d& mean, const Eigen::Matrix3d& second, unsigned count) {
  return (second / count - mean * mean.transpose()).cast<float>();
}

// ---- Fits of inverse depth over the image plane ----------------------------------------
// In the viewing frame (MomentImage), a pixel's reading is the point z (a, b, 1) on its ray,
// (a, b) = (x / z, y / z). A plane n . X = 1 has inverse depth w = 1 / z = n . (a, b, 1),
// linear in (a, b); a smooth surface is, to second order, a quadric w(a, b). Range noise lies along the rays, so it is noise in
// w alone and ordinary least squares in w is the right fit. Moments are sums over pixels of
// a^i b^j (i + j <= 4), w a^i b^j (i + j <= 2) and w^2.

// Exponents of a and b for the six monomials 1, a, b, a^2, ab, b^2.
constexpr int kMonomials = 6;
constexpr std::array<int, kMonomials> kExpA = {0, 1, 0, 2, 1, 0};
constexpr std::array<int, kMonomials> kExpB = {0, 0, 1, 0, 1, 2};

// Index of a^i b^j (i + j <= 4) among the geometric moments, of w a^i b^j (i + j <= 2)
// among the weighted ones.
constexpr int GeoIndex(int i, int j) { return (i + j) * (i + j + 1) / 2 + j; }
constexpr int kGeo = 15;
constexpr int kWeighted = 6;
constexpr int kMoments = kGeo + kWeighted + 1;  // ... and w^2 last
using Moments = std::array<double, kMoments>;

void AddMoments(Moments& m, double a, double b, double w) {
  double pa[5] = {1.0, a, a * a, a * a * a, a * a * a * a};
  double pb[5] = {1.0, b, b * b, b * b * b, b * b * b * b};
  for (int d = 0; d <= 4; ++d) {
    for (int j = 0; j <= d; ++j) m[GeoIndex(d - j, j)] += pa[d - j] * pb[j];
  }
  for (int d = 0; d <= 2; ++d) {
    for (int j = 0; j <= d; ++j) m[kGeo + GeoIndex(d - j, j)] += w * pa[d - j] * pb[j];
  }
  m[kMoments - 1] += w * w;
}

// The moments about (a0, b0), with a - a0 and b - b0 scaled by `scale` (binomial expansion);
// a plane needs those up to degree 2 only, a quadric all.
Moments Recentre(const Moments& raw, double a0, double b0, double scale, bool quadric) {
  constexpr int kBinomial[5][5] = {{1, 0, 0, 0, 0}, {1, 1, 0, 0, 0}, {1, 2, 1, 0, 0}, {1, 3, 3, 1, 0}, {1, 4, 6, 4, 1}};
  double pa[5] = {1.0, -a0, a0 * a0, -a0 * a0 * a0, a0 * a0 * a0 * a0};  // (-a0)^k
  double pb[5] = {1.0, -b0, b0 * b0, -b0 * b0 * b0, b0 * b0 * b0 * b0};
  double ps[5] = {1.0, scale, scale * scale, scale * scale * scale, scale * scale * scale * scale};
  Moments out{};
  auto shift = [&](int offset, int max_degree) {
    for (int d = 0; d <= max_degree; ++d) {
      for (int j = 0; j <= d; ++j) {
        const int i = d - j;
        double sum = 0.0;
        for (int k = 0; k <= i; ++k) {
          for (int l = 0; l <= j; ++l) {
            sum += kBinomial[i][k] * kBinomial[j][l] * pa[i - k] * pb[j - l] * raw[offset + GeoIndex(k, l)];
          }
        }
        out[offset + GeoIndex(i, j)] = sum * ps[d];
      }
    }
  };
  shift(0, quadric ? 4 : 2);
  shift(kGeo, quadric ? 2 : 1);
  out[kMoments - 1] = raw[kMoments - 1];
  return out;
}

// Relative precision of a reading (float coordinates, with room for the sums' rounding).
constexpr double kReadingPrecision = 1e-6;

// F statistic of a quadric's three curvature terms against the plane over the same `count`
// pixels (mean squared residuals): large when the surface curves within the window beyond
// what the noise explains. The floor is the readings' own precision, so an exact surface
// (float rounding only) shows no curvature.
double CurvatureF(double count, double plane_residual, double quadric_residual, double floor) {
  if (!(count > kMonomials)) return 0.0;
  return ((plane_residual - quadric_residual) / 3.0) / ((quadric_residual + floor) / (count - kMonomials));
}

// Normal (in the sensor frame) of the plane w = w0 + wa da + wb db about `at`, the absolute
// (a, b) of the centre, with da, db its offsets scaled by `scale`: w = alpha a + beta b + gamma
// is the plane (alpha, beta, gamma) . X = 1 of the viewing frame.
Eigen::Vector3f InverseDepthNormal(const Eigen::Vector3d& at, double w_offset, double scale, double w0, double wa,
                                   double wb, const Eigen::Matrix3d& to_sensor) {
  const Eigen::Vector3d n(wa * scale, wb * scale, w0 + w_offset - wa * scale * at.x() - wb * scale * at.y());
  return (to_sensor * n.normalized()).cast<float>();
}

// The plane's (constant, slope, slope) shrunk toward the quadric's at the centre, with the
// positive-part Stein factor lambda = max(0, 1 - tr(V_d) / |d|^2): d is the difference of the
// two slopes, V_d its covariance were the plane exact (for nested least-squares fits
// V_quadric - V_plane, Hausman). Where the window is symmetric about the centre the two
// slopes agree (the curvature terms are even); where it is clipped, or the pixels sit
// unevenly, the plane's slope is that of its centroid, off the centre by the curvature times
// the distance, while the quadric's, extrapolated to the centre, is unbiased but noisier:
// lambda weighs the measured gap against the noise it could be.
template <typename QuadricLdlt, typename PlaneLdlt>
Eigen::Vector3d ShrinkTowardQuadric(const QuadricLdlt& quadric_ldlt, const PlaneLdlt& plane_ldlt,
                                    const Eigen::Matrix<double, kMonomials, 1>& quadric, const Eigen::Vector3d& plane,
                                    double count, double noise) {
  const Eigen::Vector2d d = quadric.segment<2>(1) - plane.segment<2>(1);
  const double gap2 = d.squaredNorm();
  if (!(gap2 > 0.0)) return plane;
  double trace = 0.0;
  for (int k = 1; k <= 2; ++k) {
    trace += quadric_ldlt.solve(Eigen::Matrix<double, kMonomials, 1>::Unit(k))[k];
    trace -= plane_ldlt.solve(Eigen::Vector3d::Unit(k))[k];
  }
  const double sigma2 = count > kMonomials ? noise * count / (count - kMonomials) : noise;
  const double lambda = std::max(0.0, 1.0 - sigma2 * std::max(0.0, trace) / gap2);
  return plane + lambda * (quadric.head<3>() - plane);
}

struct RayFit {
  bool ok = false;
  double count = 0.0;
  double quadric_residual = 0.0;  // mean squared residual in w [1/m^2]
  double plane_residual = 0.0;
  Eigen::Vector3f quadric_normal = Eigen::Vector3f::Zero();  // at the centre (a0, b0); not oriented
  Eigen::Vector3f plane_normal = Eigen::Vector3f::Zero();
  Eigen::Vector3f shrunk_normal = Eigen::Vector3f::Zero();  // of `shrunk`, at the centre
  Eigen::Matrix<double, kMonomials, 1> quadric = Eigen::Matrix<double, kMonomials, 1>::Zero();  // in scaled offsets
  Eigen::Vector3d shrunk = Eigen::Vector3d::Zero();  // (w0, wa, wb): the plane shrunk toward the quadric
  double floor = 0.0;  // the readings' precision [1/m^2]
  Eigen::Vector3d at = Eigen::Vector3d::Zero();  // absolute (a, b) of the centre
  double w_offset = 0.0;  // absolute w = fitted w + w_offset
  double scale = 1.0;
  double spread = 0.0;  // mean squared scaled offset from the centre, per axis
  Eigen::Matrix3d to_sensor = Eigen::Matrix3d::Identity();  // the fit's (viewing) frame to the sensor frame

  double F() const { return CurvatureF(count, plane_residual, quadric_residual, floor); }

  // Largest angle [rad] between the quadric's normal at the centre and at the window's
  // half width along either image axis: how far the fitted surface turns across the window.
  double QuadricTurn() const {
    const double h = std::sqrt(3.0 * spread);
    double turn = 0.0;
    for (const auto& [da, db] : {std::pair{h, 0.0}, std::pair{-h, 0.0}, std::pair{0.0, h}, std::pair{0.0, -h}}) {
      const Eigen::Vector3f n = QuadricNormalAt(da, db);
      turn = std::max(turn, std::acos(std::clamp(static_cast<double>(n.dot(quadric_normal)), -1.0, 1.0)));
    }
    return turn;
  }
  // The quadric's normal at scaled offsets (da, db) from the centre.
  Eigen::Vector3f QuadricNormalAt(double da, double db) const {
    const Eigen::Matrix<double, kMonomials, 1>& q = quadric;
    const double w0 = q[0] + q[1] * da + q[2] * db + q[3] * da * da + q[4] * da * db + q[5] * db * db + w_offset;
    const double wa = (q[1] + 2.0 * q[3] * da + q[4] * db) * scale;  // dw/da
    const double wb = (q[2] + q[4] * da + 2.0 * q[5] * db) * scale;
    const double a = at.x() + da / scale;
    const double b = at.y() + db / scale;
    return (to_sensor * Eigen::Vector3d(wa, wb, w0 - wa * a - wb * b).normalized()).cast<float>();
  }
};

// Plane and quadric in w over moments taken about a reading (offsets from it scaled by
// `scale`); `at` holds the reading's absolute (a, b), `w_offset` what the moments' w lacks
// of the absolute inverse depth. The normals are those of the tangent plane at the
// reading: w = alpha a + beta b + gamma there is the plane (alpha, beta, gamma) . X = 1.
RayFit FitRay(const Moments& c, const Eigen::Vector3d& at, double w_offset, double scale, bool with_quadric,
              const Eigen::Matrix3d& to_sensor) {
  RayFit f;
  f.to_sensor = to_sensor;
  f.count = c[GeoIndex(0, 0)];
  if (!(f.count >= kMonomials)) return f;
  f.at = at;
  f.w_offset = w_offset;
  f.scale = scale;
  f.spread = 0.5 * (c[GeoIndex(2, 0)] + c[GeoIndex(0, 2)]) / f.count;
  {
    const double w_mean = c[kGeo + GeoIndex(0, 0)] / f.count + w_offset;  // absolute inverse depth
    f.floor = (kReadingPrecision * w_mean) * (kReadingPrecision * w_mean);
  }
  const double ww = c[kMoments - 1];
  auto normal_at = [&](double w0, double wa, double wb) {
    return InverseDepthNormal(at, w_offset, scale, w0, wa, wb, to_sensor);
  };
  // Normal equations over the six monomials; the plane's are their leading 3 x 3 block
  // (only degree 2 moments, all a plane's Recentre filled in).
  const int terms = with_quadric ? kMonomials : 3;
  Eigen::Matrix<double, kMonomials, kMonomials> Q = Eigen::Matrix<double, kMonomials, kMonomials>::Zero();
  Eigen::Matrix<double, kMonomials, 1> q = Eigen::Matrix<double, kMonomials, 1>::Zero();
  for (int r = 0; r < terms; ++r) {
    for (int s = 0; s < terms; ++s) Q(r, s) = c[GeoIndex(kExpA[r] + kExpA[s], kExpB[r] + kExpB[s])];
    q[r] = c[kGeo + GeoIndex(kExpA[r], kExpB[r])];
  }
  const Eigen::Matrix3d P = Q.topLeftCorner<3, 3>();
  const Eigen::Vector3d p = q.head<3>();
  const Eigen::LDLT<Eigen::Matrix3d> plane(P);
  if (plane.info() != Eigen::Success) return f;
  const Eigen::Vector3d theta = plane.solve(p);
  if (!theta.allFinite()) return f;
  f.plane_residual = std::max(0.0, (ww - theta.dot(p)) / f.count);
  f.plane_normal = normal_at(theta[0], theta[1], theta[2]);
  f.shrunk = theta;
  f.shrunk_normal = f.plane_normal;
  if (with_quadric) {
    const Eigen::LDLT<Eigen::Matrix<double, kMonomials, kMonomials>> quadric(Q);
    if (quadric.info() != Eigen::Success) return f;
    f.quadric = quadric.solve(q);
    if (!f.quadric.allFinite()) return f;
    f.quadric_residual = std::max(0.0, (ww - f.quadric.dot(q)) / f.count);
    f.quadric_normal = normal_at(f.quadric[0], f.quadric[1], f.quadric[2]);
    f.shrunk = ShrinkTowardQuadric(quadric, plane, f.quadric, theta, f.count, f.quadric_residual + f.floor);
    f.shrunk_normal = normal_at(f.shrunk[0], f.shrunk[1], f.shrunk[2]);
  }
  f.ok = f.plane_normal.allFinite() && (!with_quadric || (f.quadric_normal.allFinite() && f.shrunk_normal.allFinite()));
  return f;
}

// Summed-area table of the moments over an organized cloud. The rays are taken in a frame
// turned so that its z axis is the cloud's mean viewing direction (the sensor's axis for a
// depth frame; any frame with the sensor at the origin works), and (a, b, w) relative to
// the mean ray and inverse depth (which keeps the raw fourth moments small). Readings more
// than about 85 degrees off that axis are left out.
class MomentImage {
 public:
  explicit MomentImage(const pcl::PointCloud<pcl::PointXYZ>& cloud)
      : w_(static_cast<int>(cloud.width)), h_(static_cast<int>(cloud.height)) {
    Eigen::Vector3d axis = Eigen::Vector3d::Zero();
    for (const auto& q : cloud) {
      const Eigen::Vector3d d = q.getVector3fMap().cast<double>();
      if (Finite(q) && d.norm() > 0.0) axis += d.normalized();
    }
    if (axis.norm() > 0.0) {
      to_view_ = Eigen::Quaterniond::FromTwoVectors(axis.normalized(), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    }
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double count = 0.0;
    for (const auto& q : cloud) {
      if (!Viewable(q)) continue;
      sum += Raw(q);
      count += 1.0;
    }
    if (count > 0.0) reference_ = sum / count;
    table_.assign(static_cast<std::size_t>(w_ + 1) * (h_ + 1), Moments{});
    for (int v = 0; v < h_; ++v) {
      Moments row{};
      for (int u = 0; u < w_; ++u) {
        const auto& q = cloud[static_cast<std::size_t>(v) * w_ + u];
        if (Viewable(q)) {
          const Eigen::Vector3d c = Coordinates(q);
          AddMoments(row, c.x(), c.y(), c.z());
        }
        Moments& out = At(u + 1, v + 1);
        const Moments& above = At(u + 1, v);
        for (int k = 0; k < kMoments; ++k) out[k] = above[k] + row[k];
      }
    }
  }

  static bool Finite(const pcl::PointXYZ& q) { return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z); }
  // Finite and within about 85 degrees of the viewing axis.
  bool Viewable(const pcl::PointXYZ& q) const {
    if (!Finite(q)) return false;
    const Eigen::Vector3d p = q.getVector3fMap().cast<double>();
    return (to_view_ * p).z() > 0.08 * p.norm();
  }
  // (a, b, w) of a viewable reading, relative to the reference.
  Eigen::Vector3d Coordinates(const pcl::PointXYZ& q) const { return Raw(q) - reference_; }
  // Raw moments over the pixels [u0, u1] x [v0, v1] (inclusive, clipped by the caller).
  Moments Sum(int u0, int v0, int u1, int v1) const {
    Moments m;
    const Moments& a = At(u1 + 1, v1 + 1);
    const Moments& b = At(u0, v1 + 1);
    const Moments& c = At(u1 + 1, v0);
    const Moments& d = At(u0, v0);
    for (int k = 0; k < kMoments; ++k) m[k] = a[k] - b[k] - c[k] + d[k];
    return m;
  }
  // Fit over the pixels [u0, u1] x [v0, v1] about the reading with coordinates `centre`.
  RayFit Fit(int u0, int v0, int u1, int v1, const Eigen::Vector3d& centre, double scale, bool with_quadric) const {
    return FitRay(Recentre(Sum(u0, v0, u1, v1), centre.x(), centre.y(), scale, with_quadric), Absolute(centre),
                  reference_.z(), scale, with_quadric, to_view_.transpose());
  }

  // Sensor-frame normal of the plane w = w0 + wa da + wb db, offsets scaled by `scale` from
  // the reading with coordinates `centre` (as Fit's).
  Eigen::Vector3f NormalAt(const Eigen::Vector3d& centre, double scale, double w0, double wa, double wb) const {
    return InverseDepthNormal(Absolute(centre), reference_.z(), scale, w0, wa, wb, to_view_.transpose());
  }

 private:
  Eigen::Vector3d Raw(const pcl::PointXYZ& q) const {
    const Eigen::Vector3d p = to_view_ * q.getVector3fMap().cast<double>();
    return {p.x() / p.z(), p.y() / p.z(), 1.0 / p.z()};
  }
  Eigen::Vector3d Absolute(const Eigen::Vector3d& c) const { return c + reference_; }
  Moments& At(int u, int v) { return table_[static_cast<std::size_t>(v) * (w_ + 1) + u]; }
  const Moments& At(int u, int v) const { return table_[static_cast<std::size_t>(v) * (w_ + 1) + u]; }
  int w_, h_;
  Eigen::Matrix3d to_view_ = Eigen::Matrix3d::Identity();  // sensor frame -> viewing frame
  Eigen::Vector3d reference_ = Eigen::Vector3d::Zero();
  std::vector<Moments> table_;
};

// ---- Fits in a metric frame at a fold -------------------------------------------------
// At a fold the refit looks at a chosen subset of pixels, so it sums them directly, as
// heights over the tangent plane (t1, t2) of the chosen face's normal n0, about the pixel:
// z = q . (1, x, y, x^2, xy, y^2) (x, y in centimetres for conditioning), and the plane
// z = q . (1, x, y) over the same pixels beside it.
class LocalFit {
 public:
  LocalFit(const Eigen::Vector3d& origin, const Eigen::Vector3d& n0)
      : origin_(origin), n0_(n0), t1_(n0.unitOrthogonal()), t2_(n0.cross(t1_)) {}

  Eigen::Matrix<double, kMonomials, 1> Monomials(const Eigen::Vector3d& d) const {
    const double x = t1_.dot(d) * kCm;
    const double y = t2_.dot(d) * kCm;
    return (Eigen::Matrix<double, kMonomials, 1>() << 1.0, x, y, x * x, x * y, y * y).finished();
  }
  void Add(const Eigen::Vector3d& q) {
    const Eigen::Vector3d d = q - origin_;
    const Eigen::Matrix<double, kMonomials, 1> m = Monomials(d);
    const double z = n0_.dot(d);
    normal_matrix_.selfadjointView<Eigen::Lower>().rankUpdate(m);
    rhs_ += m * z;
    zz_ += z * z;
    ++count_;
  }

  struct Result {
    bool ok = false;
    unsigned count = 0;
    double quadric_residual = 0.0;  // mean squared height residual [m^2]
    double plane_residual = 0.0;    // the plane's, over the same pixels [m^2]
    double floor = 0.0;             // the readings' own precision [m^2]
    Eigen::Vector3f quadric_normal = Eigen::Vector3f::Zero();  // at the origin
    Eigen::Vector3f plane_normal = Eigen::Vector3f::Zero();
    Eigen::Vector3f shrunk_normal = Eigen::Vector3f::Zero();  // the plane shrunk toward the quadric
    Eigen::Matrix<double, kMonomials, 1> quadric = Eigen::Matrix<double, kMonomials, 1>::Zero();

    double F() const { return CurvatureF(count, plane_residual, quadric_residual, floor); }
  };

  Result Solve(unsigned min_count) const {
    Result r;
    r.count = count_;
    if (count_ < std::max<unsigned>(min_count, kMonomials + 1)) return r;
    const Eigen::Matrix<double, kMonomials, kMonomials> A = normal_matrix_.selfadjointView<Eigen::Lower>();
    const Eigen::LDLT<Eigen::Matrix<double, kMonomials, kMonomials>> ldlt(A);
    if (ldlt.info() != Eigen::Success) return r;
    r.quadric = ldlt.solve(rhs_);
    if (!r.quadric.allFinite()) return r;
    r.quadric_residual = std::max(0.0, (zz_ - r.quadric.dot(rhs_)) / count_);
    r.quadric_normal = NormalOf(r.quadric[1], r.quadric[2]);
    const Eigen::LDLT<Eigen::Matrix3d> plane_ldlt(A.topLeftCorner<3, 3>());
    const Eigen::Vector3d plane = plane_ldlt.solve(rhs_.head<3>());
    if (!plane.allFinite()) return r;
    r.plane_residual = std::max(0.0, (zz_ - plane.dot(rhs_.head<3>())) / count_);
    r.plane_normal = NormalOf(plane[1], plane[2]);
    const double precision = kReadingPrecision * origin_.norm();
    r.floor = precision * precision;
    const Eigen::Vector3d shrunk = ShrinkTowardQuadric(ldlt, plane_ldlt, r.quadric, plane, count_, r.quadric_residual + r.floor);
    r.shrunk_normal = NormalOf(shrunk[1], shrunk[2]);
    r.ok = r.quadric_normal.allFinite() && r.plane_normal.allFinite() && r.shrunk_normal.allFinite();
    return r;
  }
  // Signed height of q above the quadric `quadric` of this frame.
  double Height(const Eigen::Matrix<double, kMonomials, 1>& quadric, const Eigen::Vector3d& q) const {
    const Eigen::Vector3d d = q - origin_;
    return n0_.dot(d) - quadric.dot(Monomials(d));
  }

 private:
  // The normal of a height field with slopes (zx, zy) per centimetre at the origin.
  Eigen::Vector3f NormalOf(double zx, double zy) const {
    return (n0_ - kCm * zx * t1_ - kCm * zy * t2_).normalized().cast<float>();
  }
  static constexpr double kCm = 100.0;
  Eigen::Vector3d origin_, n0_, t1_, t2_;
  Eigen::Matrix<double, kMonomials, kMonomials> normal_matrix_ = Eigen::Matrix<double, kMonomials, kMonomials>::Zero();
  Eigen::Matrix<double, kMonomials, 1> rhs_ = Eigen::Matrix<double, kMonomials, 1>::Zero();
  double zz_ = 0.0;
  unsigned count_ = 0;
};

// Stores unit normal `n` of reading `p` in `out`, turned toward the sensor at the origin.
void StoreTowardSensor(Eigen::Vector3f n, const pcl::PointXYZ& p, pcl::Normal& out) {
  if (n.dot(-p.getVector3fMap()) < 0.0f) n = -n;
  out.normal_x = n.x();
  out.normal_y = n.y();
  out.normal_z = n.z();
}

// ---- Smooth pixels beside another face ---------------------------------------------
// A pixel that was not taken for a fold can still have a few pixels of another face in its
// window (a crease just inside its reach, which the centred quadric partly explains): they
// tilt its fit toward that face. Such pixels (their window holds a pixel whose normal turns
// from a 4-neighbour's by more than other_face_turn_deg) are refitted over the window's pixels
// whose first-pass normals are within other_face_turn_deg of theirs, in a metric frame, plane
// shrunk toward quadric. They then have no inverse-depth slope for the third-order pass.
void RefitBesideOtherFaces(const pcl::PointCloud<pcl::PointXYZ>& cloud, int r, unsigned min_count, float cos_same_face,
                           const std::vector<std::uint8_t>& folds, pcl::PointCloud<pcl::Normal>& normals,
                           std::vector<std::uint8_t>& has_slope) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  const pcl::PointCloud<pcl::Normal> first = normals;
  auto has = [&](std::size_t k) { return std::isfinite(first[k].normal_x); };
  auto normal = [&](std::size_t k) { return first[k].getNormalVector3fMap(); };
  // Summed-area table of the pixels where the normal turns (against a 4-neighbour).
  std::vector<int> turns(static_cast<std::size_t>(w + 1) * (h + 1), 0);
  auto turns_at = [&](int u, int v) -> int& { return turns[static_cast<std::size_t>(v) * (w + 1) + u]; };
  for (int v = 0; v < h; ++v) {
    int row = 0;
    for (int u = 0; u < w; ++u) {
      const std::size_t k = static_cast<std::size_t>(v) * w + u;
      if (has(k)) {
        const std::array<std::size_t, 4> nb = {u > 0 ? k - 1 : k, u + 1 < w ? k + 1 : k, v > 0 ? k - w : k,
                                               v + 1 < h ? k + w : k};
        row += std::any_of(nb.begin(), nb.end(), [&](std::size_t j) { return has(j) && normal(j).dot(normal(k)) < cos_same_face; });
      }
      turns_at(u + 1, v + 1) = turns_at(u + 1, v) + row;
    }
  }
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      if (!has(i) || folds[i]) continue;
      const int u0 = std::max(0, u - r);
      const int v0 = std::max(0, v - r);
      const int u1 = std::min(w - 1, u + r);
      const int v1 = std::min(h - 1, v + r);
      if (turns_at(u1 + 1, v1 + 1) - turns_at(u0, v1 + 1) - turns_at(u1 + 1, v0) + turns_at(u0, v0) == 0) continue;
      const Eigen::Vector3f ni = normal(i);
      LocalFit refit(cloud[i].getVector3fMap().cast<double>(), ni.cast<double>());
      for (int y = v0; y <= v1; ++y) {
        for (int x = u0; x <= u1; ++x) {
          const std::size_t k = static_cast<std::size_t>(y) * w + x;
          if (has(k) && normal(k).dot(ni) >= cos_same_face) refit.Add(cloud[k].getVector3fMap().cast<double>());
        }
      }
      const LocalFit::Result own = refit.Solve(min_count);
      if (!own.ok) continue;
      StoreTowardSensor(own.shrunk_normal, cloud[i], normals[i]);
      has_slope[i] = 0;
    }
  }
}

// ---- Third-order correction --------------------------------------------------------
// A least-squares slope over a window symmetric about the pixel takes up the surface's odd
// terms: with x, y the window's pixel offsets, w_a comes out too large by
//   <x^4> / (6 <x^2>) w_aaa + <y^2> / 2 w_abb
// (w_b alike, a and b swapped), which on the wave scene's 3 cm crests is most of the normal
// error away from its edges. Those third derivatives are second derivatives of the slope
// field, taken here as second differences of the fitted slopes over `spacing_half_windows` half
// windows (one where the face ends sooner: fold pixels and other faces have no slope), and
// the bias is removed. Pixels without both neighbours on each axis are left as they are.
void CorrectThirdOrder(const pcl::PointCloud<pcl::PointXYZ>& cloud, const MomentImage& moments, int r,
                       int spacing_half_windows, double scale, float cos_same_face, const std::vector<Eigen::Vector3d>& slopes,
                       const std::vector<std::uint8_t>& has_slope, pcl::PointCloud<pcl::Normal>& normals) {
  const int w = static_cast<int>(cloud.width);
  const int h = static_cast<int>(cloud.height);
  // Moments of the discrete offsets -r..r: <x^2> = r (r + 1) / 3, <x^4> = r (r + 1) (3 r^2 + 3 r - 1) / 15.
  const double rr = r;
  const double x2 = rr * (rr + 1.0) / 3.0;
  const double x4 = rr * (rr + 1.0) * (3.0 * rr * rr + 3.0 * rr - 1.0) / 15.0;
  const double along = x4 / (6.0 * x2);  // times the slope's second difference along its own axis / spacing^2
  const double across = x2 / 2.0;       // ... across it
  const pcl::PointCloud<pcl::Normal> first = normals;
  auto same_face = [&](std::size_t i, std::size_t k) {
    return has_slope[k] && first[k].getNormalVector3fMap().dot(first[i].getNormalVector3fMap()) > cos_same_face;
  };
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      if (!has_slope[i]) continue;
      std::array<std::size_t, 4> nb{};  // u - d, u + d, v - d, v + d
      int spacing = 0;
      for (const int d : {spacing_half_windows * r, r}) {
        if (u < d || v < d || u + d >= w || v + d >= h) continue;
        const std::size_t row = static_cast<std::size_t>(d) * w;
        const std::array<std::size_t, 4> c = {i - d, i + d, i - row, i + row};
        if (std::all_of(c.begin(), c.end(), [&](std::size_t k) { return same_face(i, k); })) {
          nb = c;
          spacing = d;
          break;
        }
      }
      if (spacing == 0) continue;
      // The window is square in pixels: work with the slopes per pixel along u and v,
      // g = J^T (w_a, w_b), J the Jacobian of the scaled (a, b) over (u, v) (from the rays).
      const double inv2 = 1.0 / (static_cast<double>(spacing) * spacing);
      auto ray = [&](std::size_t k) -> Eigen::Vector2d { return moments.Coordinates(cloud[k]).head<2>(); };
      Eigen::Matrix2d J;
      J.col(0) = (ray(nb[1]) - ray(nb[0])) * (scale / (2.0 * spacing));
      J.col(1) = (ray(nb[3]) - ray(nb[2])) * (scale / (2.0 * spacing));
      const Eigen::Matrix2d Jt = J.transpose();
      auto g = [&](std::size_t k) -> Eigen::Vector2d { return Jt * slopes[k].tail<2>(); };
      const Eigen::Vector2d g0 = g(i);
      const Eigen::Vector2d duu = (g(nb[0]) + g(nb[1]) - 2.0 * g0) * inv2;
      const Eigen::Vector2d dvv = (g(nb[2]) + g(nb[3]) - 2.0 * g0) * inv2;
      const Eigen::Vector2d corrected(g0[0] - (along * duu[0] + across * dvv[0]), g0[1] - (along * dvv[1] + across * duu[1]));
      const Eigen::Vector2d theta = Jt.partialPivLu().solve(corrected);
      if (!theta.allFinite()) continue;
      const Eigen::Vector3d& s0 = slopes[i];
      const double wa = theta[0];
      const double wb = theta[1];
      const Eigen::Vector3f n = moments.NormalAt(moments.Coordinates(cloud[i]), scale, s0[0], wa, wb);
      if (!n.allFinite()) continue;
      StoreTowardSensor(n, cloud[i], normals[i]);
    }
  }
}

// ---- The windows of one image -------------------------------------------------------
// The cloud with its summed-area tables (PCL's IntegralImage2D for the planes, glide's
// MomentImage for the inverse-depth moments) and the window sizes the options ask for.
class Windows {
 public:
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;

  Windows(const Cloud& cloud, const OrganizedNormalOptions& options)
      : cloud_(cloud),
        options_(options),
        w_(static_cast<int>(cloud.width)),
        h_(static_cast<int>(cloud.height)),
        r_(std::max(1, options.half_window)),
        min_count_(std::max(6u, static_cast<unsigned>((2 * r_ + 1) * (2 * r_ + 1) / 4))),
        cos_other_face_(static_cast<float>(std::cos(options.other_face_turn_deg * M_PI / 180.0))),
        integral_(true),
        moments_(cloud) {
    // PointXYZ is 4 floats (x, y, z, padding); the integral image counts finite elements only.
    constexpr unsigned kStride = sizeof(pcl::PointXYZ) / sizeof(float);
    integral_.setInput(reinterpret_cast<const float*>(cloud.data()), cloud.width, cloud.height, kStride,
                       kStride * cloud.width);
  }

  // Offsets along the image plane are scaled to about one per window (conditioning only).
  static constexpr double kScale = 100.0;

  const Cloud& cloud() const { return cloud_; }
  const OrganizedNormalOptions& options() const { return options_; }
  const MomentImage& moments() const { return moments_; }
  int width() const { return w_; }
  int height() const { return h_; }
  int r() const { return r_; }
  unsigned min_count() const { return min_count_; }
  float cos_other_face() const { return cos_other_face_; }

  // Plane fit over the window of half size r centred at (cu, cv), clipped to the image.
  // Without `with_normal` only the residual (the smallest eigenvalue) is computed.
  WindowFit Plane(int cu, int cv, const Eigen::Vector3d& pixel, bool with_normal) const {
    WindowFit f;
    const int u0 = std::max(0, cu - r_);
    const int v0 = std::max(0, cv - r_);
    const int u1 = std::min(w_ - 1, cu + r_);
    const int v1 = std::min(h_ - 1, cv + r_);
    if (u0 > u1 || v0 > v1) return f;
    const auto uw = static_cast<unsigned>(u1 - u0 + 1);
    const auto vh = static_cast<unsigned>(v1 - v0 + 1);
    const unsigned count = integral_.getFiniteElementsCount(u0, v0, uw, vh);
    if (count < min_count_) return f;
    const Eigen::Vector3d mean = integral_.getFirstOrderSum(u0, v0, uw, vh) / count;
    const auto s = integral_.getSecondOrderSum(u0, v0, uw, vh);  // xx xy xz yy yz zz
    Eigen::Matrix3d second;
    second << s[0], s[1], s[2], s[1], s[3], s[4], s[2], s[4], s[5];
    const Eigen::Matrix3f cov = Covariance(mean, second, count);
    const float trace = cov.trace();
    if (!(trace > 0.0f)) return f;
    float lambda0 = 0.0f;
    Eigen::Vector3f normal = Eigen::Vector3f::Zero();
    if (with_normal) {
      pcl::eigen33(cov, lambda0, normal);
      if (!normal.allFinite()) return f;
    } else {
      Eigen::Vector3f eigenvalues;
      pcl::eigen33(cov, eigenvalues);  // ascending
      lambda0 = eigenvalues.minCoeff();
      if (!std::isfinite(lambda0)) return f;
    }
    f.ok = true;
    const double offset = normal.cast<double>().dot(pixel - mean);
    f.residual = std::max(0.0f, lambda0);
    f.offset2 = offset * offset;
    f.variation = std::max(0.0f, lambda0) / trace;
    f.normal = normal;
    f.mean = mean;
    return f;
  }

  // Inverse-depth fit over the window of half size `half` centred at (cu, cv), about `centre`.
  RayFit Ray(int cu, int cv, int half, const Eigen::Vector3d& centre, bool with_quadric) const {
    const int u0 = std::max(0, cu - half);
    const int v0 = std::max(0, cv - half);
    const int u1 = std::min(w_ - 1, cu + half);
    const int v1 = std::min(h_ - 1, cv + half);
    if (u0 > u1 || v0 > v1) return RayFit{};
    RayFit f = moments_.Fit(u0, v0, u1, v1, centre, kScale, with_quadric);
    f.ok = f.ok && f.count >= min_count_;
    return f;
  }

  // Calls visit(cu, cv) for the centres of the 16 one-sided windows of pixel (u, v): shifted
  // by half the window's half size (the pixel well inside) and by the whole half size (the
  // pixel on the border), toward each of the 8 directions.
  template <typename Visit>
  void ForEachSide(int u, int v, Visit&& visit) const {
    const int shifts[2] = {std::max(1, r_ / 2), r_};
    for (const int shift : shifts) {
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          if (du != 0 || dv != 0) visit(u + du * shift, v + dv * shift);
        }
      }
    }
  }

  // Calls visit(point) for every finite pixel of the window of half size `half` at (cu, cv).
  template <typename Visit>
  void ForEachPixel(int cu, int cv, int half, Visit&& visit) const {
    for (int y = std::max(0, cv - half); y <= std::min(h_ - 1, cv + half); ++y) {
      for (int x = std::max(0, cu - half); x <= std::min(w_ - 1, cu + half); ++x) {
        const pcl::PointXYZ& q = cloud_[static_cast<std::size_t>(y) * w_ + x];
        if (MomentImage::Finite(q)) visit(q.getVector3fMap().cast<double>());
      }
    }
  }

 private:
  const Cloud& cloud_;
  const OrganizedNormalOptions& options_;
  int w_, h_;
  int r_;
  unsigned min_count_;
  float cos_other_face_;
  pcl::IntegralImage2D<float, 3> integral_;
  MomentImage moments_;
};

// ---- First pass: one pixel ------------------------------------------------------------

// Whether the centred window at pixel (u, v) straddles a fold: a one-sided plane fits far
// better, and a quadric over the centred window (`curved`) does not. A smooth surface
// curving within the window also fits one-sided planes better, where it curves less, but a
// quadric takes up its curvature; across a crease or a step a quadric stays as poor.
bool StraddlesFold(const Windows& windows, int u, int v, const Eigen::Vector3d& pixel, const Eigen::Vector3d& at,
                   const WindowFit& centred, const RayFit& curved) {
  const double ratio = windows.options().fold_residual_ratio;
  double lowest = std::numeric_limits<double>::infinity();
  windows.ForEachSide(u, v, [&](int cu, int cv) {
    const WindowFit f = windows.Plane(cu, cv, pixel, false);
    if (f.ok) lowest = std::min(lowest, f.residual);
  });
  const bool fold = !centred.ok || centred.residual > ratio * lowest;
  if (!fold || !centred.ok || !curved.ok) return fold;
  double lowest_plane = std::numeric_limits<double>::infinity();
  windows.ForEachSide(u, v, [&](int cu, int cv) {
    const RayFit f = windows.Ray(cu, cv, windows.r(), at, false);
    if (f.ok) lowest_plane = std::min(lowest_plane, f.plane_residual);
  });
  return !(curved.quadric_residual <= ratio * lowest_plane && curved.QuadricTurn() <= windows.options().smooth_turn_rad);
}

// The one-sided windows of a fold pixel that could be fitted, with their centres.
struct SideWindows {
  std::array<WindowFit, 16> fits;
  std::array<std::pair<int, int>, 16> centres;
  int count = 0;
  int face = -1;  // the pixel's own face: smallest residual plus squared distance of the pixel
};

SideWindows FitSides(const Windows& windows, int u, int v, const Eigen::Vector3d& pixel) {
  SideWindows sides;
  windows.ForEachSide(u, v, [&](int cu, int cv) {
    const WindowFit f = windows.Plane(cu, cv, pixel, true);
    if (!f.ok) return;
    const int k = sides.count++;
    sides.fits[k] = f;
    sides.centres[k] = {cu, cv};
    const WindowFit* face = sides.face < 0 ? nullptr : &sides.fits[sides.face];
    if (!face || f.residual + f.offset2 < face->residual + face->offset2) sides.face = k;
  });
  return sides;
}

// The other face at a fold: the best-fitting one-sided window whose plane turns from the
// pixel's face by more than other_face_turn_deg and that lies on one face: it fits about as
// cleanly as the pixel's face window (residual within fold_residual_ratio of it) or
// fold_residual_ratio times better than the centred window across the crease. Readings
// within inlier_sigmas rms residuals of its plane could lie on either face.
class OtherFace {
 public:
  OtherFace(const Windows& windows, const SideWindows& sides, const WindowFit& centred, double precision2)
      : sigmas_(windows.options().inlier_sigmas), precision2_(precision2) {
    const double ratio = windows.options().fold_residual_ratio;
    const WindowFit& face = sides.fits[sides.face];
    int other = -1;
    for (int k = 0; k < sides.count; ++k) {
      const WindowFit& f = sides.fits[k];
      if (std::abs(f.normal.dot(face.normal)) > windows.cos_other_face()) continue;
      const bool as_clean = f.residual <= ratio * face.residual + precision2;
      const bool beats_centred = centred.ok && ratio * f.residual <= centred.residual;
      if (!as_clean && !beats_centred) continue;
      if (other < 0 || f.residual < sides.fits[other].residual) other = k;
    }
    if (other >= 0) fit_ = &sides.fits[other];
  }

  // Whether q lies as close to the other face's plane as its own readings do.
  bool Near(const Eigen::Vector3d& q) const {
    if (!fit_) return false;
    return std::abs(fit_->normal.cast<double>().dot(q - fit_->mean)) <= sigmas_ * std::sqrt(fit_->residual + precision2_);
  }

 private:
  const WindowFit* fit_ = nullptr;
  double sigmas_;
  double precision2_;
};

// The normal at a fold pixel on `sides`' face window, refitted about the pixel: that
// window's plane is the face about its own centroid, up to r pixels away. The refit runs
// over the pixels of the centred window widened by refit_margin_px that lie on the face:
// within inlier_sigmas rms residuals of the face window's fit (its quadric where the face
// curves, its plane otherwise), and not as close to the other face. The face window's own
// normal where the refit has too few pixels.
Eigen::Vector3f RefitOnFace(const Windows& windows, int u, int v, const Eigen::Vector3d& pixel,
                            const SideWindows& sides, const OtherFace& other) {
  const OrganizedNormalOptions& o = windows.options();
  const WindowFit& face_window = sides.fits[sides.face];
  const auto [face_u, face_v] = sides.centres[sides.face];
  const Eigen::Vector3d side_normal = face_window.normal.cast<double>();
  LocalFit side_fit(pixel, side_normal);
  windows.ForEachPixel(face_u, face_v, windows.r(), [&](const Eigen::Vector3d& q) { side_fit.Add(q); });
  const LocalFit::Result face = side_fit.Solve(windows.min_count());
  const bool face_curves = face.ok && face.F() > o.curvature_f;
  const double band = o.inlier_sigmas * std::sqrt((face_curves ? face.quadric_residual : face_window.residual) + face.floor);
  auto off_face = [&](const Eigen::Vector3d& q) {
    return face_curves ? side_fit.Height(face.quadric, q) : side_normal.dot(q - face_window.mean);
  };
  LocalFit refit(pixel, side_normal);
  windows.ForEachPixel(u, v, windows.r() + o.refit_margin_px, [&](const Eigen::Vector3d& q) {
    if (std::abs(off_face(q)) <= band && !other.Near(q)) refit.Add(q);
  });
  const LocalFit::Result own = refit.Solve(windows.min_count());
  return own.ok ? own.shrunk_normal : face_window.normal;
}

// What the first pass found at one pixel.
struct PixelNormal {
  enum class Kind { kNone, kCrease, kNormal } kind = Kind::kNone;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // not yet oriented; kNormal only
  double variation = 0.0;  // of the plane window the normal comes from
  bool fold = false;
  std::optional<Eigen::Vector3d> slope;  // (w0, wa, wb) of the shrunk inverse-depth fit, smooth pixels only
};

// The first pass at a finite pixel (u, v): the centred window's shrunk inverse-depth plane
// where the surface is smooth, the pixel's own face at a fold, nothing on a crease.
PixelNormal FirstPassNormal(const Windows& windows, int u, int v) {
  const pcl::PointXYZ& p = windows.cloud()[static_cast<std::size_t>(v) * windows.width() + u];
  const Eigen::Vector3d pixel = p.getVector3fMap().cast<double>();
  const bool viewable = windows.moments().Viewable(p);
  const Eigen::Vector3d at = viewable ? windows.moments().Coordinates(p) : Eigen::Vector3d::Zero();
  const WindowFit centred = windows.Plane(u, v, pixel, true);
  const RayFit curved = viewable ? windows.Ray(u, v, windows.r(), at, true) : RayFit{};
  PixelNormal out;
  out.fold = StraddlesFold(windows, u, v, pixel, at, centred, curved);
  if (!out.fold) {
    // The inverse-depth plane shrunk toward the quadric at the pixel (ShrinkTowardQuadric):
    // a plane's normal is that of its centroid, off the pixel where the window is clipped.
    out.kind = PixelNormal::Kind::kNormal;
    out.variation = centred.variation;
    out.normal = centred.normal;
    if (curved.ok) {
      out.normal = curved.shrunk_normal;
      out.slope = curved.shrunk;
    }
    return out;
  }
  const SideWindows sides = FitSides(windows, u, v, pixel);
  if (sides.face < 0) return out;
  const double precision2 = (kReadingPrecision * pixel.norm()) * (kReadingPrecision * pixel.norm());
  const OtherFace other(windows, sides, centred, precision2);
  if (other.Near(pixel)) {  // on the crease, where the surface has no normal
    out.kind = PixelNormal::Kind::kCrease;
    return out;
  }
  out.kind = PixelNormal::Kind::kNormal;
  out.variation = sides.fits[sides.face].variation;
  out.normal = RefitOnFace(windows, u, v, pixel, sides, other);
  return out;
}

// The first pass over every finite pixel: normals (toward the sensor) with their windows'
// surface variation in `normals`, creases in `at_crease`, and what the later passes need.
void FirstPass(const Windows& windows, pcl::PointCloud<pcl::Normal>& normals, std::vector<std::uint8_t>& at_crease,
               std::vector<std::uint8_t>& folds, std::vector<Eigen::Vector3d>& slopes,
               std::vector<std::uint8_t>& has_slope) {
  for (int v = 0; v < windows.height(); ++v) {
    for (int u = 0; u < windows.width(); ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * windows.width() + u;
      const pcl::PointXYZ& p = windows.cloud()[i];
      if (!MomentImage::Finite(p)) continue;
      const PixelNormal found = FirstPassNormal(windows, u, v);
      if (found.kind == PixelNormal::Kind::kCrease) at_crease[i] = 1;
      if (found.kind != PixelNormal::Kind::kNormal) continue;
      StoreTowardSensor(found.normal.normalized(), p, normals[i]);
      normals[i].curvature = static_cast<float>(found.variation);
      folds[i] = found.fold ? 1 : 0;
      if (found.slope) {
        slopes[i] = *found.slope;
        has_slope[i] = 1;
      }
    }
  }
}

void RequireOption(bool ok, const char* name, double value, const char* expected) {
  if (!ok) {
    throw std::invalid_argument(
        fmt::format("OrganizedNormalOptions: {} = {} is out of range (expected {})", name, value, expected));
  }
}

}  // namespace

void OrganizedNormalOptions::Validate() const {
  RequireOption(half_window >= 1, "half_window", half_window, "at least 1 px");
  RequireOption(fold_residual_ratio > 1.0 && std::isfinite(fold_residual_ratio), "fold_residual_ratio",
                fold_residual_ratio, "a finite ratio > 1");
  RequireOption(curvature_f > 0.0 && std::isfinite(curvature_f), "curvature_f", curvature_f, "a finite F > 0");
  RequireOption(smooth_turn_rad > 0.0 && smooth_turn_rad <= M_PI, "smooth_turn_rad", smooth_turn_rad, "(0, pi] rad");
  RequireOption(inlier_sigmas > 0.0 && std::isfinite(inlier_sigmas), "inlier_sigmas", inlier_sigmas, "a finite count > 0");
  RequireOption(other_face_turn_deg > 0.0 && other_face_turn_deg < 90.0, "other_face_turn_deg", other_face_turn_deg,
                "(0, 90) deg");
  RequireOption(third_order_spacing >= 1, "third_order_spacing", third_order_spacing, "at least 1 half window");
  RequireOption(refit_margin_px >= 0, "refit_margin_px", refit_margin_px, "at least 0 px");
}

OrganizedNormals EstimateOrganizedNormals(const Eigen::Matrix3Xf& points, int width, int height,
                                          const OrganizedNormalOptions& options) {
  options.Validate();
  if (width < 0 || height < 0 || points.cols() != static_cast<Eigen::Index>(width) * height) {
    throw std::invalid_argument(fmt::format("EstimateOrganizedNormals: {} points for a {} x {} grid (expected {})",
                                            points.cols(), width, height,
                                            static_cast<long long>(width) * static_cast<long long>(height)));
  }
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  pcl::PointCloud<pcl::PointXYZ> cloud(static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height));
  for (Eigen::Index i = 0; i < points.cols(); ++i) cloud[static_cast<std::size_t>(i)].getVector3fMap() = points.col(i);
  pcl::PointCloud<pcl::Normal> normals(cloud.width, cloud.height, pcl::Normal(kNaN, kNaN, kNaN, kNaN));
  std::vector<std::uint8_t> at_crease(cloud.size(), 0);
  if (width > 0 && height > 0) {
    const Windows windows(cloud, options);
    // Per pixel, the (w0, wa, wb) of the centred window's fit where the surface is smooth
    // there, for the third-order correction.
    std::vector<Eigen::Vector3d> slopes(cloud.size(), Eigen::Vector3d::Zero());
    std::vector<std::uint8_t> has_slope(cloud.size(), 0);
    std::vector<std::uint8_t> folds(cloud.size(), 0);
    FirstPass(windows, normals, at_crease, folds, slopes, has_slope);
    RefitBesideOtherFaces(cloud, windows.r(), windows.min_count(), windows.cos_other_face(), folds, normals, has_slope);
    CorrectThirdOrder(cloud, windows.moments(), windows.r(), options.third_order_spacing, Windows::kScale,
                      windows.cos_other_face(), slopes, has_slope, normals);
  }
  OrganizedNormals out;
  out.normals.resize(3, points.cols());
  out.variation.resize(points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const pcl::Normal& n = normals[static_cast<std::size_t>(i)];
    out.normals.col(i) = Eigen::Vector3f(n.normal_x, n.normal_y, n.normal_z);
    out.variation[i] = n.curvature;
  }
  out.at_crease = std::move(at_crease);
  return out;
}

}  // namespace glide::internal
