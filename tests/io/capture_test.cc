#include "io/capture.h"

#include <gtest/gtest.h>

#include "io/formats.h"
#include "tests/io/io_test_util.h"
#include "tests/support/test_support.h"

namespace glide {
namespace {

CameraIntrinsics SmallCamera() {
  CameraIntrinsics camera;
  camera.width = 16;
  camera.height = 12;
  camera.fx = camera.fy = 20.0;
  camera.cx = 7.5;
  camera.cy = 5.5;
  return camera;
}

DepthImage Flat(int width, int height, std::uint16_t value) {
  DepthImage depth;
  depth.width = width;
  depth.height = height;
  depth.data.assign(static_cast<std::size_t>(width) * height, value);
  return depth;
}

TEST(Capture, ReadsEveryFile) {
  test::TempDir dir;
  WriteCameraJson(dir / "camera.json", SmallCamera());
  WriteDepthPng(dir / "depth.png", Flat(16, 12, 800));
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.1, 0.2, 0.9);
  WriteExtrinsicsJson(dir / "extrinsics.json", T);
  ContactSample contact;
  contact.t = 0.5;
  contact.p_base_tool = {0.3, 0.0, 0.31};
  contact.f_surface = {0.0, 0.0, 9.5};
  WriteContactsCsv(dir / "contacts.csv", {contact});
  TriangleMesh mesh;
  mesh.vertices = Eigen::Matrix3d::Identity();
  mesh.triangles.resize(3, 1);
  mesh.triangles << 0, 1, 2;
  WriteMeshPly(dir / "truth.ply", mesh);
  test::WriteText(dir / "scene.json", R"({"seed": 7, "tool_radius_m": 0.005})");

  const Capture capture = ReadCapture(dir.path());
  EXPECT_EQ(capture.frames[0].width, 16);
  EXPECT_EQ(capture.frames[0].at(3, 4), 800);
  EXPECT_EQ(capture.camera.fx, 20.0);
  ASSERT_TRUE(capture.T_base_camera.has_value());
  EXPECT_EQ(capture.T_base_camera->translation().z(), 0.9);
  ASSERT_TRUE(capture.contacts.has_value());
  EXPECT_EQ(capture.contacts->at(0).f_surface.z(), 9.5);
  ASSERT_TRUE(capture.truth.has_value());
  EXPECT_EQ(capture.truth->triangles.cols(), 1);
  ASSERT_TRUE(capture.scene.has_value());
  EXPECT_EQ((*capture.scene)["seed"], 7);
}

TEST(Capture, OptionalFilesMayBeAbsent) {
  test::TempDir dir;
  WriteCameraJson(dir / "camera.json", SmallCamera());
  WriteDepthPng(dir / "depth.png", Flat(16, 12, 0));
  const Capture capture = ReadCapture(dir.path());
  EXPECT_FALSE(capture.T_base_camera.has_value());
  EXPECT_FALSE(capture.contacts.has_value());
  EXPECT_FALSE(capture.truth.has_value());
  EXPECT_FALSE(capture.scene.has_value());
}

TEST(Capture, RejectsDepthSizeNotMatchingCamera) {
  test::TempDir dir;
  WriteCameraJson(dir / "camera.json", SmallCamera());
  WriteDepthPng(dir / "depth.png", Flat(12, 16, 500));
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth.png", "12x16 but camera.json says 16x12");
}

TEST(Capture, RejectsMissingOrBadFiles) {
  test::TempDir dir;
  test::ExpectInputError([&] { ReadCapture(dir / "nowhere"); }, dir / "nowhere", "capture folder not found");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "camera.json", "not found");
  WriteCameraJson(dir / "camera.json", SmallCamera());
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth.png", "not found");
  WriteDepthPng(dir / "depth.png", Flat(16, 12, 500));
  test::WriteText(dir / "extrinsics.json", R"({"T_base_camera": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]})");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "extrinsics.json", "rigid");
  std::filesystem::remove(dir / "extrinsics.json");
  test::WriteText(dir / "contacts.csv", "t,x,y,z,fx,fy,fz\n0,1,2,3,4,5,nan\n");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "contacts.csv", "line 2");
  std::filesystem::remove(dir / "contacts.csv");
  test::WriteText(dir / "scene.json", "{oops");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "scene.json", "not valid JSON");
}

TEST(Capture, ReadsTheFramesOfDepthFolderInLexicalOrderOfTheirNames) {
  test::TempDir dir;
  WriteCameraJson(dir / "camera.json", SmallCamera());
  std::filesystem::create_directories(dir / "depth");
  // Written out of order; "000010" sorts after "000002" by name as by number (zero-padded).
  WriteDepthPng(dir / "depth" / "000010.png", Flat(16, 12, 810));
  WriteDepthPng(dir / "depth" / "000000.png", Flat(16, 12, 800));
  WriteDepthPng(dir / "depth" / "000002.png", Flat(16, 12, 802));
  test::WriteText(dir / "depth" / ".DS_Store", "finder");  // hidden files are skipped
  const Capture capture = ReadCapture(dir.path());
  ASSERT_EQ(capture.frames.size(), 3u);
  EXPECT_EQ(capture.frames[0].at(0, 0), 800);
  EXPECT_EQ(capture.frames[1].at(0, 0), 802);
  EXPECT_EQ(capture.frames[2].at(0, 0), 810);
  EXPECT_TRUE(IsCaptureFolder(dir.path()));
  EXPECT_EQ(CaptureDepthPath(dir.path()), dir / "depth");
}

TEST(Capture, RefusesAmbiguousOrBadDepthFoldersNamingThem) {
  test::TempDir dir;
  WriteCameraJson(dir / "camera.json", SmallCamera());
  std::filesystem::create_directories(dir / "depth");
  EXPECT_FALSE(IsCaptureFolder(dir / "nowhere"));
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth", "no depth frame");
  WriteDepthPng(dir / "depth" / "000000.png", Flat(16, 12, 800));
  WriteDepthPng(dir / "depth.png", Flat(16, 12, 800));
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir.path(), "both depth.png and depth/");
  std::filesystem::remove(dir / "depth.png");
  WriteDepthPng(dir / "depth" / "000001.png", Flat(12, 16, 800));
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth" / "000001.png", "but camera.json says 16x12");
  std::filesystem::remove(dir / "depth" / "000001.png");
  test::WriteText(dir / "depth" / "notes.txt", "frames of Monday");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth" / "notes.txt", "not a depth frame");
  std::filesystem::remove(dir / "depth" / "notes.txt");
  test::WriteText(dir / "depth" / "000003.png", "not a png");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "depth" / "000003.png", "PNG");
  std::filesystem::remove(dir / "depth" / "000003.png");
  EXPECT_EQ(ReadCapture(dir.path()).frames.size(), 1u);
}

TEST(Capture, ReadsTheViewsOfAMultiViewCaptureAndRefusesMixedOnes) {
  test::TempDir dir;
  for (const char* name : {"side", "front"}) {
    std::filesystem::create_directories(dir / "views" / name);
    WriteCameraJson(dir / "views" / name / "camera.json", SmallCamera());
    WriteDepthPng(dir / "views" / name / "depth.png", Flat(16, 12, name[0] == 'f' ? 700 : 900));
    WriteExtrinsicsJson(dir / "views" / name / "extrinsics.json", Eigen::Isometry3d::Identity());
  }
  test::WriteText(dir / "scene.json", R"({"seed": 3})");
  const Capture capture = ReadCapture(dir.path());
  ASSERT_EQ(capture.views.size(), 2u);
  EXPECT_TRUE(capture.frames.empty());
  EXPECT_EQ(capture.views[0].folder.filename(), "front");  // lexical order
  EXPECT_EQ(capture.views[0].frames[0].at(0, 0), 700);
  EXPECT_EQ(capture.views[1].frames[0].at(0, 0), 900);
  EXPECT_TRUE(capture.scene.has_value());
  EXPECT_TRUE(IsCaptureFolder(dir.path()));

  WriteCameraJson(dir / "camera.json", SmallCamera());
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir.path(), "both views/ and camera.json");
  std::filesystem::remove(dir / "camera.json");
  test::WriteText(dir / "views" / "notes.txt", "two views");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "views" / "notes.txt", "not a view");
  std::filesystem::remove(dir / "views" / "notes.txt");
  std::filesystem::create_directories(dir / "views" / "front" / "views");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "views" / "front", "do not nest");
  std::filesystem::remove_all(dir / "views");
  std::filesystem::create_directories(dir / "views");
  test::ExpectInputError([&] { ReadCapture(dir.path()); }, dir / "views", "no view");
}

}  // namespace
}  // namespace glide
