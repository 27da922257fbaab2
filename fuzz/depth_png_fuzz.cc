// Fuzz target: a capture folder's depth.png read and checked against a fixed camera.json,
// then back-projected (the path every depth frame takes).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_support.h"
#include "io/capture.h"
#include "io/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = glide::fuzz::WriteInput(data, size, "depth.png");
  GLIDE_FUZZ_EXPECT_GLIDE_ERRORS({
    const glide::DepthImage depth = glide::ReadDepthPng(path);
    glide::CameraIntrinsics camera;
    camera.width = depth.width;
    camera.height = depth.height;
    camera.fx = camera.fy = 365.0;
    camera.cx = depth.width / 2.0;
    camera.cy = depth.height / 2.0;
    glide::ValidateDepthAgainstCamera(depth, camera, path);
    (void)glide::BackProjectDepth(depth, camera);
  });
  return 0;
}
