// io hot paths: back-projecting a Kinect V2 depth frame (with the cached per-pixel rays),
// undistorting every pixel (glide's inverse against OpenCV's), and the PCD/PLY readers.

#include <benchmark/benchmark.h>

#include <cstdint>
#include <filesystem>

#include "apps/synth/synth.h"
#include "io/capture.h"
#include "io/formats.h"
#include "io/undistort_internal.h"

namespace {

// The iai_kinect2 calibration glide synth uses, with a depth offset as the real one has.
glide::CameraIntrinsics KinectV2() {
  glide::CameraIntrinsics camera = glide::synth::KinectV2Intrinsics(true);
  camera.depth_offset_m = -0.0134;
  return camera;
}

glide::DepthImage Frame(const glide::CameraIntrinsics& camera) {
  glide::DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  for (int i = 0; i < camera.width * camera.height; ++i)
    depth.data.push_back(static_cast<std::uint16_t>(800 + i % 700));
  return depth;
}

void BM_BackProjectCachedRays(benchmark::State& state) {
  const auto camera = KinectV2();
  const auto depth = Frame(camera);
  for (auto _ : state) benchmark::DoNotOptimize(glide::BackProjectDepth(depth, camera));
}
BENCHMARK(BM_BackProjectCachedRays)->Unit(benchmark::kMillisecond);

// Every pixel's undistorted ray: glide's inverse (Newton in SIMD lanes, io/undistort.cc)
// and, as the baseline in the same run, cv::undistortPoints iterated to convergence, which
// PixelRays called before.
void BM_PixelRaysUndistortWholeFrame(benchmark::State& state) {
  const auto camera = KinectV2();
  for (auto _ : state) benchmark::DoNotOptimize(glide::PixelRays(camera));
}
BENCHMARK(BM_PixelRaysUndistortWholeFrame)->Unit(benchmark::kMillisecond);

void BM_PixelRaysUndistortWholeFrameOpenCv(benchmark::State& state) {
  const auto camera = KinectV2();
  Eigen::Matrix2Xd pixels(2, static_cast<Eigen::Index>(camera.width) * camera.height);
  for (Eigen::Index i = 0; i < pixels.cols(); ++i) pixels.col(i) << static_cast<double>(i % camera.width), static_cast<double>(i / camera.width);
  for (auto _ : state) benchmark::DoNotOptimize(glide::internal::UndistortOpenCv(camera, pixels));
}
BENCHMARK(BM_PixelRaysUndistortWholeFrameOpenCv)->Unit(benchmark::kMillisecond);

void BM_WriteReadOrganizedPcd(benchmark::State& state) {
  const auto camera = KinectV2();
  glide::SurfaceCloud cloud;
  cloud.points = glide::BackProjectDepth(Frame(camera), camera);
  cloud.width = camera.width;
  cloud.height = camera.height;
  const auto path = std::filesystem::temp_directory_path() / "glide_io_bench.pcd";
  for (auto _ : state) {
    glide::WriteCloud(path, cloud);
    benchmark::DoNotOptimize(glide::ReadCloud(path));
  }
  std::filesystem::remove(path);
}
BENCHMARK(BM_WriteReadOrganizedPcd)->Unit(benchmark::kMillisecond);

}  // namespace
