// The inverse of the distortion model (io/undistort.cc) against cv::undistortPoints, the
// forward model (ProjectPoint) and its fold: every pixel of a full Kinect V2 frame.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "io/capture.h"
#include "io/error.h"
#include "io/undistort_internal.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

// Agreement with OpenCV, the contract of the inverse [px].
constexpr double kAgreementPx = 1e-6;

CameraIntrinsics BundledCamera() { return ReadCameraJson(test::SourceDir() / "datasets/mirror/camera.json"); }

// The bundled camera's size and focal lengths with other distortion coefficients.
CameraIntrinsics WithDistortion(double k1, double k2, double p1, double p2, double k3) {
  CameraIntrinsics camera = BundledCamera();
  camera.distortion = std::array<double, 5>{k1, k2, p1, p2, k3};
  return camera;
}

Eigen::Matrix2Xd PixelGrid(const CameraIntrinsics& camera) {
  Eigen::Matrix2Xd pixels(2, static_cast<Eigen::Index>(camera.width) * camera.height);
  for (Eigen::Index i = 0; i < pixels.cols(); ++i) pixels.col(i) << static_cast<double>(i % camera.width), static_cast<double>(i / camera.width);
  return pixels;
}

double ReprojectionErrorPx(const CameraIntrinsics& camera, const Eigen::Vector2d& ray, const Eigen::Vector2d& pixel) {
  return (ProjectPoint(camera, {ray.x(), ray.y(), 1.0}) - pixel).cwiseAbs().maxCoeff();
}

struct Comparison {
  Eigen::Index compared = 0;      // pixels where OpenCV's answer reprojects within 1e-9 px
  Eigen::Index nan_rays = 0;      // pixels PixelRays leaves without a ray
  Eigen::Index missed = 0;        // of those, pixels OpenCV inverts
  double worst_vs_opencv = 0.0;   // [px], over the compared pixels
  double worst_round_trip = 0.0;  // [px], over every pixel with a ray
};

// PixelRays against cv::undistortPoints (both in pixels: the difference of the normalized
// coordinates times the focal length) and against the forward model.
Comparison CompareWithOpenCv(const CameraIntrinsics& camera) {
  const Eigen::Matrix2Xd rays = PixelRays(camera);
  const Eigen::Matrix2Xd pixels = PixelGrid(camera);
  const Eigen::Matrix2Xd reference = internal::UndistortOpenCv(camera, pixels);
  Comparison result;
  for (Eigen::Index i = 0; i < rays.cols(); ++i) {
    const bool opencv_converged =
        ReprojectionErrorPx(camera, reference.col(i), pixels.col(i)) <= internal::kUndistortTolerancePx;
    if (std::isnan(rays(0, i)) || std::isnan(rays(1, i))) {
      ++result.nan_rays;
      result.missed += opencv_converged ? 1 : 0;
      continue;
    }
    result.worst_round_trip = std::max(result.worst_round_trip, ReprojectionErrorPx(camera, rays.col(i), pixels.col(i)));
    if (!opencv_converged) continue;
    ++result.compared;
    const double dx = std::abs(rays(0, i) - reference(0, i)) * camera.fx;
    const double dy = std::abs(rays(1, i) - reference(1, i)) * camera.fy;
    result.worst_vs_opencv = std::max({result.worst_vs_opencv, dx, dy});
  }
  return result;
}

TEST(Undistort, BundledCameraAgreesWithOpenCvOverTheWholeFrame) {
  const CameraIntrinsics camera = BundledCamera();
  const Comparison c = CompareWithOpenCv(camera);
  EXPECT_EQ(c.nan_rays, 0);
  EXPECT_EQ(c.compared, static_cast<Eigen::Index>(camera.width) * camera.height);  // OpenCV converges everywhere
  EXPECT_LT(c.worst_vs_opencv, kAgreementPx);
  EXPECT_LT(c.worst_round_trip, 1e-8);
}

struct DistortionCase {
  std::string name;
  std::array<double, 5> k;  // k1, k2, p1, p2, k3
};

class UndistortCases : public ::testing::TestWithParam<DistortionCase> {};

// Strong distortion, both ways, and tangential terms, over the same 512 x 424 frame; where
// the model folds back inside the frame (the barrel cases' corners), PixelRays leaves NaN
// and UndistortFold below checks those pixels.
TEST_P(UndistortCases, AgreesWithOpenCvWhereItConverges) {
  const auto& [k1, k2, p1, p2, k3] = GetParam().k;
  const CameraIntrinsics camera = WithDistortion(k1, k2, p1, p2, k3);
  const Comparison c = CompareWithOpenCv(camera);
  const Eigen::Index pixels = static_cast<Eigen::Index>(camera.width) * camera.height;
  EXPECT_GT(c.compared, pixels * 9 / 10);
  EXPECT_LT(c.worst_vs_opencv, kAgreementPx);
  EXPECT_LT(c.worst_round_trip, 1e-8);
  // Every pixel OpenCV inverts has a ray here too (the fallback keeps those Newton leaves).
  EXPECT_EQ(c.missed, 0);
}

INSTANTIATE_TEST_SUITE_P(
    Distortions, UndistortCases,
    ::testing::Values(DistortionCase{"StrongBarrel", {-0.35, 0.12, 0.0, 0.0, -0.02}},
                      DistortionCase{"StrongPincushion", {0.3, 0.1, 0.0, 0.0, 0.05}},
                      DistortionCase{"Tangential", {0.05, -0.02, 0.004, -0.006, 0.0}},
                      DistortionCase{"BarrelWithTangential", {-0.2, 0.05, -0.003, 0.002, 0.0}}),
    [](const auto& test_info) { return test_info.param.name; });

// k1 = -0.5 alone: the radial profile r (1 - 0.5 r^2) peaks at r^2 = 2/3, where it reaches
// rd_max = sqrt(2/3) (2/3). A pixel whose distorted radius exceeds rd_max (the frame's
// corners) has no inverse, and one just inside it has a spurious second root beyond the
// peak: both must come out NaN, never a wrong ray; the rest must reproject.
TEST(UndistortFold, PixelsBeyondTheFoldHaveNoRay) {
  const CameraIntrinsics camera = WithDistortion(-0.5, 0.0, 0.0, 0.0, 0.0);
  const Eigen::Matrix2Xd rays = PixelRays(camera);
  const Eigen::Matrix2Xd pixels = PixelGrid(camera);
  const double rd_max = std::sqrt(2.0 / 3.0) * (2.0 / 3.0);
  Eigen::Index beyond = 0, near_fold = 0;
  for (Eigen::Index i = 0; i < rays.cols(); ++i) {
    const double xd = (pixels(0, i) - camera.cx) / camera.fx, yd = (pixels(1, i) - camera.cy) / camera.fy;
    const double rd = std::hypot(xd, yd);
    const bool has_ray = !std::isnan(rays(0, i)) && !std::isnan(rays(1, i));
    if (rd > rd_max) {
      ++beyond;
      EXPECT_FALSE(has_ray) << "pixel " << i << " at distorted radius " << rd;
    } else if (has_ray) {
      EXPECT_LT(rays.col(i).squaredNorm(), 2.0 / 3.0) << "pixel " << i << ": the root beyond the fold";
      EXPECT_LT(ReprojectionErrorPx(camera, rays.col(i), pixels.col(i)), 1e-8) << i;
    } else {
      // Only just inside the peak, where the Jacobian vanishes and a pixel's ray moves by
      // hundreds of pixels per pixel, may a pixel go without.
      ++near_fold;
      EXPECT_GT(rd, 0.99 * rd_max) << "pixel " << i;
    }
  }
  EXPECT_GT(beyond, 1000);  // the corners of the frame
  EXPECT_LT(near_fold, rays.cols() / 100);
  // Those pixels read as no depth.
  DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  depth.data.assign(static_cast<std::size_t>(camera.width) * camera.height, 1000);
  const Eigen::Matrix3Xd points = BackProjectDepth(depth, camera);
  EXPECT_TRUE(points.col(0).array().isNaN().all());  // the top-left corner
  EXPECT_TRUE(points.col(points.cols() / 2 + camera.width / 2).allFinite());  // the centre
}

TEST(Undistort, PixelRayIsThePixelRaysColumn) {
  const CameraIntrinsics camera = BundledCamera();
  const Eigen::Matrix2Xd rays = PixelRays(camera);
  for (const auto& [u, v] : std::vector<std::pair<int, int>>{{0, 0}, {511, 0}, {0, 423}, {511, 423}, {243, 207}, {100, 300}}) {
    const Eigen::Vector3d ray = PixelRay(camera, u, v);
    const Eigen::Index i = static_cast<Eigen::Index>(v) * camera.width + u;
    EXPECT_EQ(ray.x(), rays(0, i));
    EXPECT_EQ(ray.y(), rays(1, i));
    EXPECT_EQ(ray.z(), 1.0);
  }
}

TEST(Undistort, RejectsBadCamerasWithAClearError) {
  CameraIntrinsics nan_coefficient = BundledCamera();
  (*nan_coefficient.distortion)[1] = std::nan("");
  EXPECT_THAT([&] { (void)PixelRays(nan_coefficient); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("distortion k2 is nan")));
  EXPECT_THAT([&] { (void)PixelRay(nan_coefficient, 1.0, 2.0); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("distortion k2 is nan")));
  CameraIntrinsics zero_focal = BundledCamera();
  zero_focal.fy = 0.0;
  EXPECT_THAT([&] { (void)PixelRays(zero_focal); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("fy is 0, expected a finite positive number")));
  EXPECT_THAT([&] { (void)PixelRay(zero_focal, 1.0, 2.0); },
              ::testing::ThrowsMessage<InputError>(::testing::HasSubstr("fy is 0")));
}

}  // namespace
}  // namespace glide
