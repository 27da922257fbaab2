// The inverse of OpenCV's 5-coefficient (Brown-Conrady) distortion model, for PixelRay and
// PixelRays. The forward model maps normalized undistorted coordinates (x, y) = (X/Z, Y/Z)
// to normalized distorted ones (docs/formats.md):
//
//   r2 = x^2 + y^2,  R = 1 + k1 r2 + k2 r2^2 + k3 r2^3
//   xd = x R + 2 p1 x y + p2 (r2 + 2 x^2)
//   yd = y R + p1 (r2 + 2 y^2) + 2 p2 x y
//
// and a pixel (u, v) sees xd = (u - cx) / fx, yd = (v - cy) / fy. The inverse has no closed
// form. cv::undistortPoints iterates x <- (xd - tangential(x)) / R(x), a fixed point that
// converges linearly (at the Kinect V2's corners by a factor of about 3.5 per iteration,
// some 30 iterations to 1e-12 px), point by point: 72 ms for a 512 x 424 frame here. Here Newton's method solves f(x, y) = (xd, yd) with the
// forward model's analytic Jacobian (symmetric: both off-diagonal terms are d xd / dy)
//
//   R' = dR/dr2 = k1 + 2 k2 r2 + 3 k3 r2^2
//   a = d xd/dx = R + 2 x^2 R' + 2 p1 y + 6 p2 x
//   b = d xd/dy = d yd/dx = 2 x y R' + 2 p1 x + 2 p2 y
//   c = d yd/dy = R + 2 y^2 R' + 6 p1 y + 2 p2 x
//   (x, y) -= [c -b; -b a] (f - (xd, yd)) / (a c - b^2)
//
// started from one fixed-point step, x = (xd - tangential(xd)) / R(xd), whose error is of
// order k1^2 r^5. Newton converges quadratically from there: on the bundled Kinect V2
// calibration three steps bring every pixel of the frame within 1e-9 px of its reprojection
// (measured; most pixels need two); kNewtonSteps = 4 leaves margin for stronger distortion.
// The fixed step count keeps the loop branch-free, so it runs in SIMD lanes (Highway, every
// x86 target, picked at run time as in surface/distance_field.cc) and is deterministic.
//
// Every pixel is then checked: its ray must reproject within kUndistortTolerancePx, the
// Jacobian must be invertible (a c - b^2 > 0), and r2 must lie inside the radius where the
// radial profile r R(r^2) still increases (d(r R)/dr = 1 + 3 k1 r2 + 5 k2 r2^2 + 7 k3 r2^3
// > 0 from the centre out). Beyond that radius the model folds back: pixels there have a
// second, spurious root, or none (strong barrel distortion at the corners of a wide frame).
// Pixels failing the check go to cv::undistortPoints, whose answer is checked the same way;
// a pixel that fails both gets a NaN ray rather than a wrong one.

#include <cmath>
#include <cstddef>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "io/undistort.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep

#include <hwy/highway.h>

#ifndef GLIDE_IO_UNDISTORT_MODEL
#define GLIDE_IO_UNDISTORT_MODEL
namespace glide::internal {
// The camera as the kernels read it (plain doubles across the dispatch boundary).
struct DistortionInverse {
  double fx, fy, cx, cy;
  double k1, k2, p1, p2, k3;
  double fold_r2;  // first r2 where d(r R)/dr reaches 0; +inf if never
};
// Spans are padded to a multiple of this many doubles, a multiple of every target's lane
// count (checked per target below).
constexpr std::size_t kSpanPad = 16;
}  // namespace glide::internal
#endif

HWY_BEFORE_NAMESPACE();
namespace glide {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

constexpr int kNewtonSteps = 4;
static_assert(internal::kSpanPad % (HWY_MAX_BYTES / sizeof(double)) == 0, "spans must hold whole vectors");

// Broadcast coefficients, built once per span.
template <class D>
struct Coefficients {
  explicit Coefficients(D d, const internal::DistortionInverse& m)
      : k1(hn::Set(d, m.k1)),
        k2(hn::Set(d, m.k2)),
        k3(hn::Set(d, m.k3)),
        p1(hn::Set(d, m.p1)),
        p2(hn::Set(d, m.p2)),
        one(hn::Set(d, 1.0)),
        two(hn::Set(d, 2.0)),
        three(hn::Set(d, 3.0)),
        six(hn::Set(d, 6.0)) {}
  hn::Vec<D> k1, k2, k3, p1, p2, one, two, three, six;
};

// Forward model at (x, y) minus the target (xd, yd): (ex, ey); the Jacobian [a b; b c].
template <class D, class V = hn::Vec<D>>
HWY_INLINE void Evaluate(const Coefficients<D>& k, V xd, V yd, V x, V y, V& ex, V& ey, V& a, V& b, V& c, V& r2) {
  const V xx = hn::Mul(x, x);
  const V yy = hn::Mul(y, y);
  const V xy = hn::Mul(x, y);
  r2 = hn::Add(xx, yy);
  const V radial = hn::MulAdd(r2, hn::MulAdd(r2, hn::MulAdd(r2, k.k3, k.k2), k.k1), k.one);
  const V slope = hn::MulAdd(r2, hn::MulAdd(hn::Mul(k.three, k.k3), r2, hn::Mul(k.two, k.k2)), k.k1);  // R'
  const V two_xy = hn::Mul(k.two, xy);
  // xd(x, y) - xd = x R + p1 (2 x y) + p2 (r2 + 2 x^2) - xd, and likewise for y.
  ex = hn::Sub(hn::MulAdd(x, radial, hn::MulAdd(k.p1, two_xy, hn::Mul(k.p2, hn::MulAdd(k.two, xx, r2)))), xd);
  ey = hn::Sub(hn::MulAdd(y, radial, hn::MulAdd(k.p2, two_xy, hn::Mul(k.p1, hn::MulAdd(k.two, yy, r2)))), yd);
  const V two_slope = hn::Mul(k.two, slope);
  const V two_p1 = hn::Mul(k.two, k.p1);
  const V two_p2 = hn::Mul(k.two, k.p2);
  a = hn::Add(hn::MulAdd(two_slope, xx, radial), hn::MulAdd(two_p1, y, hn::Mul(hn::Mul(k.six, k.p2), x)));
  b = hn::MulAdd(slope, two_xy, hn::MulAdd(two_p1, x, hn::Mul(two_p2, y)));
  c = hn::Add(hn::MulAdd(two_slope, yy, radial), hn::MulAdd(hn::Mul(k.six, k.p1), y, hn::Mul(two_p2, x)));
}

// The check every pixel passes: reprojection error [px] where the inverse is admissible
// (invertible Jacobian, inside the fold radius), +inf where it is not.
template <class D, class V = hn::Vec<D>>
HWY_INLINE V CheckedError(D d, const internal::DistortionInverse& m, const Coefficients<D>& k, V xd, V yd, V x, V y) {
  V ex, ey, a, b, c, r2;
  Evaluate(k, xd, yd, x, y, ex, ey, a, b, c, r2);
  const V error = hn::Max(hn::Abs(hn::Mul(ex, hn::Set(d, m.fx))), hn::Abs(hn::Mul(ey, hn::Set(d, m.fy))));
  const auto admissible = hn::And(hn::Gt(hn::NegMulAdd(b, b, hn::Mul(a, c)), hn::Zero(d)), hn::Lt(r2, hn::Set(d, m.fold_r2)));
  return hn::IfThenElse(admissible, error, hn::Set(d, HUGE_VAL));
}

// Pixels (u0 + i, v), i < count (a multiple of the lane count; the caller pads): undistorted
// (x, y) and their checked reprojection error [px].
void UndistortSpan(const internal::DistortionInverse& m, double u0, double v, std::size_t count,
                   double* HWY_RESTRICT x_out, double* HWY_RESTRICT y_out, double* HWY_RESTRICT error_out) {
  using D = hn::ScalableTag<double>;
  using V = hn::Vec<D>;
  const D d;
  const Coefficients<D> k(d, m);
  const V cx = hn::Set(d, m.cx);
  const V fx = hn::Set(d, m.fx);
  const V yd = hn::Set(d, (v - m.cy) / m.fy);
  const V yd2 = hn::Mul(yd, yd);
  for (std::size_t i = 0; i < count; i += hn::Lanes(d)) {
    const V u = hn::Add(hn::Set(d, u0), hn::Iota(d, static_cast<double>(i)));
    const V xd = hn::Div(hn::Sub(u, cx), fx);
    // Start: one fixed-point step from the distorted point, (xd - tangential(xd)) / R(xd);
    // where R(xd) <= 0 (far out in strong barrel distortion) the distorted point itself.
    const V r2 = hn::MulAdd(xd, xd, yd2);
    const V radial = hn::MulAdd(r2, hn::MulAdd(r2, hn::MulAdd(r2, k.k3, k.k2), k.k1), k.one);
    const V two_xy = hn::Mul(k.two, hn::Mul(xd, yd));
    const V tx = hn::MulAdd(k.p1, two_xy, hn::Mul(k.p2, hn::MulAdd(k.two, hn::Mul(xd, xd), r2)));
    const V ty = hn::MulAdd(k.p2, two_xy, hn::Mul(k.p1, hn::MulAdd(k.two, yd2, r2)));
    const auto usable = hn::Gt(radial, hn::Zero(d));
    V x = hn::IfThenElse(usable, hn::Div(hn::Sub(xd, tx), radial), xd);
    V y = hn::IfThenElse(usable, hn::Div(hn::Sub(yd, ty), radial), yd);
    for (int step = 0; step < kNewtonSteps; ++step) {
      V ex, ey, a, b, c, s;
      Evaluate(k, xd, yd, x, y, ex, ey, a, b, c, s);
      const V inverse_det = hn::Div(k.one, hn::NegMulAdd(b, b, hn::Mul(a, c)));
      x = hn::Sub(x, hn::Mul(hn::NegMulAdd(b, ey, hn::Mul(c, ex)), inverse_det));
      y = hn::Sub(y, hn::Mul(hn::NegMulAdd(b, ex, hn::Mul(a, ey)), inverse_det));
    }
    hn::StoreU(x, d, x_out + i);
    hn::StoreU(y, d, y_out + i);
    hn::StoreU(CheckedError(d, m, k, xd, yd, x, y), d, error_out + i);
  }
}

// The same check for given pixels (u, v) and candidate (x, y), count padded as above.
void CheckSpan(const internal::DistortionInverse& m, const double* HWY_RESTRICT u, const double* HWY_RESTRICT v,
               const double* HWY_RESTRICT x, const double* HWY_RESTRICT y, std::size_t count,
               double* HWY_RESTRICT error_out) {
  using D = hn::ScalableTag<double>;
  const D d;
  const Coefficients<D> k(d, m);
  for (std::size_t i = 0; i < count; i += hn::Lanes(d)) {
    const auto xd = hn::Div(hn::Sub(hn::LoadU(d, u + i), hn::Set(d, m.cx)), hn::Set(d, m.fx));
    const auto yd = hn::Div(hn::Sub(hn::LoadU(d, v + i), hn::Set(d, m.cy)), hn::Set(d, m.fy));
    hn::StoreU(CheckedError(d, m, k, xd, yd, hn::LoadU(d, x + i), hn::LoadU(d, y + i)), d, error_out + i);
  }
}

}  // namespace HWY_NAMESPACE
}  // namespace glide
HWY_AFTER_NAMESPACE();

#if HWY_ONCE

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <vector>

#include "io/undistort_internal.h"

namespace glide::internal {

HWY_EXPORT(UndistortSpan);
HWY_EXPORT(CheckSpan);

namespace {

std::size_t Padded(std::size_t n) { return (n + kSpanPad - 1) / kSpanPad * kSpanPad; }

// First r2 > 0 where g(r2) = d(r R)/dr = 1 + 3 k1 r2 + 5 k2 r2^2 + 7 k3 r2^3 reaches 0, +inf
// if it never does. g(0) = 1; g is monotone between the roots of g' = 3 k1 + 10 k2 s +
// 21 k3 s^2, so it crosses 0 first inside the first of those intervals whose right end is
// <= 0, and bisection finds the crossing there.
double FoldR2(double k1, double k2, double k3) {
  const auto g = [&](double s) { return 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3)); };
  std::vector<double> ends;
  const double qa = 21.0 * k3, qb = 10.0 * k2, qc = 3.0 * k1;
  if (qa != 0.0) {
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc >= 0.0) {
      ends.push_back((-qb - std::sqrt(disc)) / (2.0 * qa));
      ends.push_back((-qb + std::sqrt(disc)) / (2.0 * qa));
    }
  } else if (qb != 0.0) {
    ends.push_back(-qc / qb);
  }
  std::erase_if(ends, [](double s) { return !(s > 0.0); });
  std::sort(ends.begin(), ends.end());
  // The last interval runs to +inf: g ends negative there iff its leading term is negative;
  // doubling finds a right end with g <= 0.
  double far = std::max(1.0, ends.empty() ? 1.0 : 2.0 * ends.back());
  const bool ends_negative = k3 != 0.0 ? k3 < 0.0 : (k2 != 0.0 ? k2 < 0.0 : k1 < 0.0);
  if (ends_negative) {
    while (g(far) > 0.0 && far < 1e300) far *= 2.0;
    ends.push_back(far);
  }
  double lo = 0.0;
  for (double hi : ends) {
    if (g(hi) <= 0.0) {
      for (int i = 0; i < 200 && lo < hi; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        (g(mid) > 0.0 ? lo : hi) = mid;
      }
      return hi;
    }
    lo = hi;
  }
  return std::numeric_limits<double>::infinity();
}

DistortionInverse MakeInverse(const CameraIntrinsics& camera) {
  const auto& [k1, k2, p1, p2, k3] = *camera.distortion;
  return {camera.fx, camera.fy, camera.cx, camera.cy, k1, k2, p1, p2, k3, FoldR2(k1, k2, k3)};
}

// The pixels Newton left unconverged: cv::undistortPoints, checked the same way; NaN where
// that fails too.
void ResolveWithOpenCv(const CameraIntrinsics& camera, const DistortionInverse& m, const std::vector<Eigen::Index>& pending,
                       double u0, double v0, int cols, Eigen::Matrix2Xd& rays, Eigen::Index* unresolved) {
  const std::size_t n = Padded(pending.size());
  std::vector<double> u(n, u0), v(n, v0), x(n, 0.0), y(n, 0.0), error(n);
  Eigen::Matrix2Xd pixels(2, static_cast<Eigen::Index>(pending.size()));
  for (std::size_t i = 0; i < pending.size(); ++i) {
    u[i] = u0 + static_cast<double>(pending[i] % cols);
    v[i] = v0 + static_cast<double>(pending[i] / cols);
    pixels.col(static_cast<Eigen::Index>(i)) << u[i], v[i];
  }
  const Eigen::Matrix2Xd fallback = UndistortOpenCv(camera, pixels);
  for (std::size_t i = 0; i < pending.size(); ++i) {
    x[i] = fallback(0, static_cast<Eigen::Index>(i));
    y[i] = fallback(1, static_cast<Eigen::Index>(i));
  }
  HWY_DYNAMIC_DISPATCH(CheckSpan)(m, u.data(), v.data(), x.data(), y.data(), n, error.data());
  Eigen::Index failed = 0;
  for (std::size_t i = 0; i < pending.size(); ++i) {
    const bool ok = error[i] <= kUndistortTolerancePx;
    failed += ok ? 0 : 1;
    rays.col(pending[i]) << (ok ? x[i] : std::nan("")), (ok ? y[i] : std::nan(""));
  }
  if (unresolved != nullptr) *unresolved = failed;
}

}  // namespace

Eigen::Matrix2Xd UndistortPixelGrid(const CameraIntrinsics& camera, double u0, double v0, int cols, int rows,
                                    Eigen::Index* unresolved) {
  const DistortionInverse m = MakeInverse(camera);
  const std::size_t width = static_cast<std::size_t>(cols);
  const std::size_t n = Padded(width);
  std::vector<double> x(n), y(n), error(n);
  Eigen::Matrix2Xd rays(2, static_cast<Eigen::Index>(cols) * rows);
  std::vector<Eigen::Index> pending;
  for (int row = 0; row < rows; ++row) {
    HWY_DYNAMIC_DISPATCH(UndistortSpan)(m, u0, v0 + row, n, x.data(), y.data(), error.data());
    double* out = rays.data() + 2 * static_cast<Eigen::Index>(row) * cols;
    for (std::size_t i = 0; i < width; ++i) {
      out[2 * i] = x[i];
      out[2 * i + 1] = y[i];
      // Written as "not <=" so that a NaN error goes to the fallback too.
      if (!(error[i] <= kUndistortTolerancePx)) pending.push_back(static_cast<Eigen::Index>(row) * cols + static_cast<Eigen::Index>(i));
    }
  }
  if (unresolved != nullptr) *unresolved = 0;
  if (!pending.empty()) ResolveWithOpenCv(camera, m, pending, u0, v0, cols, rays, unresolved);
  return rays;
}

Eigen::Matrix2Xd UndistortOpenCv(const CameraIntrinsics& camera, const Eigen::Matrix2Xd& pixels) {
  const cv::Matx33d K(camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0);
  const auto& d = *camera.distortion;
  const cv::Matx<double, 1, 5> D(d[0], d[1], d[2], d[3], d[4]);
  std::vector<cv::Point2d> in(static_cast<std::size_t>(pixels.cols()));
  for (Eigen::Index i = 0; i < pixels.cols(); ++i) in[static_cast<std::size_t>(i)] = {pixels(0, i), pixels(1, i)};
  std::vector<cv::Point2d> out;
  cv::undistortPoints(in, out, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-12));
  Eigen::Matrix2Xd normalized(2, pixels.cols());
  for (Eigen::Index i = 0; i < pixels.cols(); ++i) {
    normalized(0, i) = out[static_cast<std::size_t>(i)].x;
    normalized(1, i) = out[static_cast<std::size_t>(i)].y;
  }
  return normalized;
}

}  // namespace glide::internal

#endif  // HWY_ONCE
