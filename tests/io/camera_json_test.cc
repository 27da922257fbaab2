#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "io/capture.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

CameraIntrinsics Kinect() {
  CameraIntrinsics camera;
  camera.width = 512;
  camera.height = 424;
  camera.fx = 366.9475727006411;
  camera.fy = 364.79117165721783;
  camera.cx = 242.9855168277512;
  camera.cy = 207.69853575457685;
  camera.depth_scale = 0.001;
  camera.distortion = std::array<double, 5>{0.0965, -0.283, 0.000159, -0.000508, 0.105};
  camera.depth_offset_m = -0.0133;
  return camera;
}

TEST(CameraJson, RoundTripIsExact) {
  test::TempDir dir;
  const CameraIntrinsics camera = Kinect();
  WriteCameraJson(dir / "camera.json", camera);
  const CameraIntrinsics back = ReadCameraJson(dir / "camera.json");
  EXPECT_EQ(back.width, camera.width);
  EXPECT_EQ(back.height, camera.height);
  EXPECT_EQ(back.fx, camera.fx);
  EXPECT_EQ(back.fy, camera.fy);
  EXPECT_EQ(back.cx, camera.cx);
  EXPECT_EQ(back.cy, camera.cy);
  EXPECT_EQ(back.depth_scale, camera.depth_scale);
  EXPECT_EQ(back.depth_offset_m, camera.depth_offset_m);
  ASSERT_TRUE(back.distortion.has_value());
  EXPECT_EQ(*back.distortion, *camera.distortion);
}

TEST(CameraJson, OptionalKeysTakeDefaults) {
  test::TempDir dir;
  const auto path = dir / "camera.json";
  test::WriteText(path, R"({"width": 4, "height": 3, "fx": 10, "fy": 11, "cx": 1.5, "cy": 1})");
  const CameraIntrinsics camera = ReadCameraJson(path);
  EXPECT_EQ(camera.depth_scale, 0.001);
  EXPECT_EQ(camera.depth_offset_m, 0.0);
  EXPECT_FALSE(camera.distortion.has_value());
  EXPECT_EQ(camera.fy, 11.0);
}

TEST(CameraJson, RejectsBadFiles) {
  test::TempDir dir;
  const auto path = dir / "camera.json";
  const auto expect = [&](const std::string& text, const std::string& fragment) {
    test::WriteText(path, text);
    test::ExpectInputError([&] { ReadCameraJson(path); }, path, fragment);
  };
  expect(R"({"width": 4, "height": 3, "fy": 11, "cx": 1.5, "cy": 1})", "missing key 'fx'");
  expect(R"({"width": 4, "height": 3, "fx": NaN, "fy": 11, "cx": 1.5, "cy": 1})", "not valid JSON");
  expect(R"({"width": 4, "height": 3, "fx": 1e999, "fy": 11, "cx": 1.5, "cy": 1})", "number overflow");
  expect(R"({"width": 4, "height": 3, "fx": -10, "fy": 11, "cx": 1.5, "cy": 1})", "expected > 0");
  expect(R"({"width": 4, "height": 3, "fx": 0, "fy": 11, "cx": 1.5, "cy": 1})", "expected > 0");
  expect(R"({"width": 4.5, "height": 3, "fx": 10, "fy": 11, "cx": 1.5, "cy": 1})", "positive integer");
  expect(R"({"width": 4, "height": 3, "fx": "10", "fy": 11, "cx": 1.5, "cy": 1})", "expected a number");
  expect(R"({"width": 4, "height": 3, "fx": 10, "fy": 11, "cx": null, "cy": 1})", "'cx'");
  expect(R"({"width": 4, "height": 3, "fx": 10, "fy": 11, "cx": 1, "cy": 1, "distortion": [1, 2]})",
         "[k1, k2, p1, p2, k3]");
  expect(R"({"width": 4, "height": 3, "fx": 10, "fy": 11, "cx": 1, "cy": 1, "depth_scale": 0})", "'depth_scale'");
  expect(R"({"width": 4, "height": 3,)", "not valid JSON");
  expect("[1, 2, 3]", "expected a JSON object");
  test::ExpectInputError([&] { ReadCameraJson(dir / "missing.json"); }, dir / "missing.json", "not found");
}

Eigen::Isometry3d SomePose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized())).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.356, -0.1, 1.2);
  return T;
}

TEST(ExtrinsicsJson, RoundTripIsExact) {
  test::TempDir dir;
  const Eigen::Isometry3d T = SomePose();
  WriteExtrinsicsJson(dir / "extrinsics.json", T);
  const Eigen::Isometry3d back = ReadExtrinsicsJson(dir / "extrinsics.json");
  EXPECT_EQ((back.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 0.0);
}

std::string MatrixJson(const Eigen::Matrix4d& M) {
  std::string text = R"({"T_base_camera": [)";
  for (int i = 0; i < 16; ++i) text += fmt::format("{}{}", i ? ", " : "", M(i / 4, i % 4));
  return text + "]}";
}

TEST(ExtrinsicsJson, RejectsNonRigidAndMalformed) {
  test::TempDir dir;
  const auto path = dir / "extrinsics.json";
  const auto expect = [&](const std::string& text, const std::string& fragment) {
    test::WriteText(path, text);
    test::ExpectInputError([&] { ReadExtrinsicsJson(path); }, path, fragment);
  };
  Eigen::Matrix4d scaled = SomePose().matrix();
  scaled.topLeftCorner<3, 3>() *= 1.01;
  expect(MatrixJson(scaled), "not a rigid transform");
  Eigen::Matrix4d sheared = SomePose().matrix();
  sheared(0, 1) += 0.05;
  expect(MatrixJson(sheared), "not a rigid transform");
  Eigen::Matrix4d reflected = SomePose().matrix();
  reflected.col(2) *= -1.0;
  expect(MatrixJson(reflected), "determinant");
  Eigen::Matrix4d last_row = SomePose().matrix();
  last_row(3, 0) = 0.2;
  expect(MatrixJson(last_row), "expected [0 0 0 1]");
  expect(R"({"T_base_camera": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0]})", "16 numbers");
  expect(R"({"T_base_camera": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, null]})", "[15]");
  expect(R"({"T": []})", "missing key 'T_base_camera'");
  // Printed with 7 significant digits, a rotation stays rigid within the tolerance.
  Eigen::Matrix4d printed = SomePose().matrix();
  std::string text = R"({"T_base_camera": [)";
  for (int i = 0; i < 16; ++i) text += fmt::format("{}{:.7g}", i ? ", " : "", printed(i / 4, i % 4));
  test::WriteText(path, text + "]}");
  EXPECT_NO_THROW(ReadExtrinsicsJson(path));
}

TEST(ExtrinsicsJson, WriterRejectsNonRigid) {
  test::TempDir dir;
  Eigen::Isometry3d T = SomePose();
  T.linear() *= 2.0;
  EXPECT_THROW(WriteExtrinsicsJson(dir / "extrinsics.json", T), InputError);
  EXPECT_FALSE(std::filesystem::exists(dir / "extrinsics.json"));
}

}  // namespace
}  // namespace glide
