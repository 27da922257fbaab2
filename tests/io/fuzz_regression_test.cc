// The io fuzz targets' findings and seeds, replayed (tests/support/fuzz_replay.h).

#include <gtest/gtest.h>

#include <map>
#include <string>

#include "io/capture.h"
#include "io/formats.h"
#include "tests/support/fuzz_replay.h"

namespace glide {
namespace {

// The same calls as fuzz/TARGET_fuzz.cc.
const std::map<std::string, test::FuzzTarget>& Targets() {
  static const std::map<std::string, test::FuzzTarget> targets = {
      {"camera_json", {"camera.json", [](const auto& p) { (void)ReadCameraJson(p); }}},
      {"extrinsics_json", {"extrinsics.json", [](const auto& p) { (void)ReadExtrinsicsJson(p); }}},
      {"contacts_csv", {"contacts.csv", [](const auto& p) { (void)ReadContactsCsv(p); }}},
      {"points_csv", {"points.csv", [](const auto& p) { (void)ReadPointsCsv(p); }}},
      {"trajectory_csv", {"trajectory.csv", [](const auto& p) { (void)ReadTrajectoryCsv(p); }}},
      {"cloud_csv", {"cloud.csv", [](const auto& p) { (void)ReadCloud(p); }}},
      {"cloud_pcd", {"cloud.pcd", [](const auto& p) { (void)ReadCloud(p); }}},
      {"cloud_ply", {"cloud.ply", [](const auto& p) { (void)ReadCloud(p); }}},
      {"mesh_ply", {"mesh.ply", [](const auto& p) { (void)ReadMeshPly(p); }}},
      {"depth_png",
       {"depth.png",
        [](const auto& p) {
          const DepthImage depth = ReadDepthPng(p);
          CameraIntrinsics camera;
          camera.width = depth.width;
          camera.height = depth.height;
          camera.fx = camera.fy = 365.0;
          camera.cx = depth.width / 2.0;
          camera.cy = depth.height / 2.0;
          ValidateDepthAgainstCamera(depth, camera, p);
          (void)BackProjectDepth(depth, camera);
        }}},
  };
  return targets;
}

TEST(FuzzRegressions, IoFindingsAreCleanInputErrors) {
  for (const auto& [name, target] : Targets()) test::ExpectFindingsAreInputErrors(name, target);
}

TEST(FuzzSeeds, IoSeedsReadCleanly) {
  for (const auto& [name, target] : Targets()) test::ExpectSeedsRead(name, target);
}

}  // namespace
}  // namespace glide
