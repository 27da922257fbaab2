#include "io/kinect2_calibration.h"

#include <gtest/gtest.h>

#include "io/capture.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

// The layout iai_kinect2's calibration tool writes (OpenCV FileStorage).
constexpr const char* kIrYaml = R"(%YAML:1.0
cameraMatrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 3.6e+02, 0., 2.5e+02, 0., 3.7e+02, 2.0e+02, 0., 0., 1. ]
distortionCoefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0.1, -0.2, 0.001, -0.002, 0.05 ]
)";

TEST(Kinect2Calibration, ReadsIrAndDepthFiles) {
  test::TempDir dir;
  test::WriteText(dir / "calib_ir.yaml", kIrYaml);
  test::WriteText(dir / "calib_depth.yaml", "%YAML:1.0\ndepthShift: -12.5\n");
  const CameraIntrinsics camera = ReadIaiKinect2Calibration(dir / "calib_ir.yaml", dir / "calib_depth.yaml");
  EXPECT_EQ(camera.width, 512);
  EXPECT_EQ(camera.height, 424);
  EXPECT_EQ(camera.fx, 360.0);
  EXPECT_EQ(camera.fy, 370.0);
  EXPECT_EQ(camera.cx, 250.0);
  EXPECT_EQ(camera.cy, 200.0);
  ASSERT_TRUE(camera.distortion);
  EXPECT_EQ((*camera.distortion)[4], 0.05);
  EXPECT_DOUBLE_EQ(camera.depth_offset_m, -0.0125);
  const CameraIntrinsics no_depth = ReadIaiKinect2Calibration(dir / "calib_ir.yaml", std::nullopt, 640, 480);
  EXPECT_EQ(no_depth.depth_offset_m, 0.0);
  EXPECT_EQ(no_depth.width, 640);
}

TEST(Kinect2Calibration, RejectsMissingAndGarbledFiles) {
  test::TempDir dir;
  const auto ir = dir / "calib_ir.yaml";
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, std::nullopt); }, ir, "not found");
  test::WriteText(ir, "%YAML:1.0\ncameraMatrix: [ 1, 2\n");
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, std::nullopt); }, ir, "FileStorage");
  test::WriteText(ir, "%YAML:1.0\nsomething: 3\n");
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, std::nullopt); }, ir, "missing key 'cameraMatrix'");
  std::string no_distortion = kIrYaml;
  no_distortion = no_distortion.substr(0, no_distortion.find("distortionCoefficients"));
  test::WriteText(ir, no_distortion);
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, std::nullopt); }, ir, "'distortionCoefficients'");
  std::string negative = kIrYaml;
  negative.replace(negative.find("3.6e+02"), 7, "-3.6e+02");
  test::WriteText(ir, negative);
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, std::nullopt); }, ir, "fx");
  test::WriteText(ir, kIrYaml);
  const auto depth = dir / "calib_depth.yaml";
  test::WriteText(depth, "%YAML:1.0\nshift: 3\n");
  test::ExpectInputError([&] { ReadIaiKinect2Calibration(ir, depth); }, depth, "missing key 'depthShift'");
}

TEST(Kinect2Calibration, CommandWritesCameraJson) {
  test::TempDir dir;
  test::WriteText(dir / "calib_ir.yaml", kIrYaml);
  const auto out = dir / "camera.json";
  const auto result = test::RunGlide({"camera", "import", "--ir", (dir / "calib_ir.yaml").string(), "--out",
                                      out.string(), "--width", "640", "--height", "480"});
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const CameraIntrinsics camera = ReadCameraJson(out);
  EXPECT_EQ(camera.width, 640);
  EXPECT_EQ(camera.fx, 360.0);
  EXPECT_NE(test::ReadText(out).find("\"provenance\""), std::string::npos);

  const auto missing =
      test::RunGlide({"camera", "import", "--ir", (dir / "nope.yaml").string(), "--out", (dir / "x.json").string()});
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("nope.yaml: file not found"), std::string::npos) << missing.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.json"));
  const auto usage = test::RunGlide({"camera", "import", "--out", (dir / "x.json").string()});
  EXPECT_EQ(usage.exit_code, 2);
}

}  // namespace
}  // namespace glide
