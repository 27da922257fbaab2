#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <random>
#include <vector>

#include "io/capture.h"
#include "io/error.h"

namespace glide {
namespace {

CameraIntrinsics KinectLike(bool distorted) {
  CameraIntrinsics camera;
  camera.width = 128;  // a quarter-size Kinect V2 frame keeps the test fast
  camera.height = 106;
  camera.fx = 366.9 / 4;
  camera.fy = 364.8 / 4;
  camera.cx = 243.0 / 4;
  camera.cy = 207.7 / 4;
  camera.depth_scale = 0.0001;  // 0.1 mm units: quantisation stays far below the tolerance
  if (distorted) camera.distortion = std::array<double, 5>{0.0966, -0.283, 0.000159, -0.000508, 0.105};
  return camera;
}

// Depth frame of the plane n . p = d (camera frame), rendered by intersecting PixelRay.
DepthImage RenderPlane(const CameraIntrinsics& camera, const Eigen::Vector3d& n, double d) {
  DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = PixelRay(camera, u, v);
      const double z = d / n.dot(ray);
      const double units = (z - camera.depth_offset_m) / camera.depth_scale;
      depth.data.push_back(static_cast<std::uint16_t>(std::lround(units)));
    }
  }
  return depth;
}

void ExpectOnPlane(const CameraIntrinsics& camera) {
  const Eigen::Vector3d n = Eigen::Vector3d(0.1, -0.2, 1.0).normalized();
  const double d = 1.1;
  DepthImage depth = RenderPlane(camera, n, d);
  depth.data[17] = 0;  // no reading
  const Eigen::Matrix3Xd points = BackProjectDepth(depth, camera);
  ASSERT_EQ(points.cols(), static_cast<Eigen::Index>(depth.data.size()));
  EXPECT_TRUE(points.col(17).array().isNaN().all());
  double worst = 0.0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    if (i == 17) continue;
    ASSERT_TRUE(points.col(i).allFinite()) << i;
    worst = std::max(worst, std::abs(n.dot(points.col(i)) - d));
    // Each point projects back onto its own pixel.
    const Eigen::Vector2d uv = ProjectPoint(camera, points.col(i));
    EXPECT_NEAR(uv.x(), static_cast<double>(i % camera.width), 1e-6);
    EXPECT_NEAR(uv.y(), static_cast<double>(i / camera.width), 1e-6);
  }
  EXPECT_LT(worst, 1e-4);  // 0.05 mm quantisation at most
}

TEST(CameraModel, PinholeBackProjectionLandsOnPlane) { ExpectOnPlane(KinectLike(false)); }

TEST(CameraModel, DistortedBackProjectionLandsOnPlane) { ExpectOnPlane(KinectLike(true)); }

TEST(CameraModel, DepthOffsetShiftsZ) {
  CameraIntrinsics camera = KinectLike(false);
  camera.depth_scale = 0.001;
  camera.depth_offset_m = -0.0133;
  DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  depth.data.assign(static_cast<std::size_t>(camera.width) * camera.height, 1000);
  const Eigen::Matrix3Xd points = BackProjectDepth(depth, camera);
  EXPECT_NEAR(points(2, 0), 1.0 - 0.0133, 1e-12);
  // Pixel (0, 0) lies on the ray through it.
  EXPECT_NEAR(points(0, 0), (0.0 - camera.cx) / camera.fx * points(2, 0), 1e-12);
}

TEST(CameraModel, ProjectPixelRayRoundTripOverTheWholeImage) {
  const CameraIntrinsics camera = KinectLike(true);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u_dist(0.0, camera.width - 1.0), v_dist(0.0, camera.height - 1.0);
  for (int i = 0; i < 500; ++i) {
    const double u = u_dist(rng), v = v_dist(rng);
    const Eigen::Vector3d ray = PixelRay(camera, u, v);
    EXPECT_EQ(ray.z(), 1.0);
    const Eigen::Vector2d uv = ProjectPoint(camera, 2.5 * ray);
    EXPECT_NEAR(uv.x(), u, 1e-6);
    EXPECT_NEAR(uv.y(), v, 1e-6);
  }
  // The corners, where distortion is strongest.
  for (const auto& [u, v] : std::vector<std::pair<double, double>>{{0, 0}, {127, 0}, {0, 105}, {127, 105}}) {
    const Eigen::Vector2d uv = ProjectPoint(camera, PixelRay(camera, u, v));
    EXPECT_NEAR(uv.x(), u, 1e-6);
    EXPECT_NEAR(uv.y(), v, 1e-6);
  }
}

TEST(CameraModel, ProjectPointAgreesWithOpenCv) {
  const CameraIntrinsics camera = KinectLike(true);
  std::vector<cv::Point3d> points = {{0.1, -0.05, 1.0}, {-0.4, 0.3, 0.9}, {0.0, 0.0, 2.0}, {0.5, 0.45, 1.2}};
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const auto& k = *camera.distortion;
  const std::vector<double> D(k.begin(), k.end());
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, D, expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d uv = ProjectPoint(camera, {points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(uv.x(), expected[i].x, 1e-9);
    EXPECT_NEAR(uv.y(), expected[i].y, 1e-9);
  }
  EXPECT_TRUE(ProjectPoint(camera, {0.1, 0.1, -1.0}).array().isNaN().all());
}

TEST(CameraModel, CachedAndExplicitRaysAgree) {
  const CameraIntrinsics a = KinectLike(true);
  CameraIntrinsics b = a;
  b.fx *= 1.1;  // a different camera must not reuse the cached rays
  const Eigen::Vector3d n(0, 0, 1);
  const DepthImage depth = RenderPlane(a, n, 1.0);
  const Eigen::Matrix3Xd first = BackProjectDepth(depth, a);
  const Eigen::Matrix3Xd other = BackProjectDepth(depth, b);
  const Eigen::Matrix3Xd again = BackProjectDepth(depth, a);
  const Eigen::Matrix3Xd explicit_rays = BackProjectDepth(depth, a, PixelRays(a));
  EXPECT_EQ(first, again);
  EXPECT_EQ(first, explicit_rays);
  EXPECT_GT((first - other).cwiseAbs().maxCoeff(), 1e-3);
  const Eigen::Vector3d corner = PixelRay(b, 0, 0);
  EXPECT_NEAR(other(0, 0) / other(2, 0), corner.x(), 1e-12);
}

TEST(CameraModel, FloatBackProjectionIsTheDoubleOneRounded) {
  const CameraIntrinsics camera = KinectLike(true);
  DepthImage depth = RenderPlane(camera, Eigen::Vector3d(0.1, 0.2, 1.0).normalized(), 1.0);
  depth.data[5] = 0;
  const Eigen::Matrix3Xd expected = BackProjectDepth(depth, camera);
  std::vector<float> xyz(4 * depth.data.size(), -1.0f);  // stride 4, as a PCL cloud
  EXPECT_EQ(BackProjectDepthInto(depth, camera, xyz.data(), 4), static_cast<long long>(depth.data.size()) - 1);
  for (Eigen::Index i = 0; i < expected.cols(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const float got = xyz[static_cast<std::size_t>(4 * i + k)];
      if (i == 5) {
        EXPECT_TRUE(std::isnan(got));
      } else {
        EXPECT_EQ(got, static_cast<float>(expected(k, i))) << i;
      }
    }
    EXPECT_EQ(xyz[static_cast<std::size_t>(4 * i + 3)], -1.0f);  // the padding is left alone
  }
}

TEST(CameraModel, RejectsMismatchedSizes) {
  const CameraIntrinsics camera = KinectLike(false);
  DepthImage depth;
  depth.width = 10;
  depth.height = 10;
  depth.data.assign(100, 1);
  EXPECT_THROW(BackProjectDepth(depth, camera), InputError);
}

}  // namespace
}  // namespace glide
