// FuseDepthFrames on frames with known truth: a tilted plane seen by a small camera, each
// frame with independent Gaussian range noise rounded to 1 mm units, as a Kinect V2 writes it.

#include "perception/depth_fusion.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "tests/io/io_test_util.h"

namespace glide {
namespace {

constexpr int kWidth = 96, kHeight = 80;
constexpr double kNoiseMm = 2.0;

CameraIntrinsics SmallCamera() {
  CameraIntrinsics c;
  c.width = kWidth;
  c.height = kHeight;
  c.fx = c.fy = 80.0;
  c.cx = (kWidth - 1) / 2.0;
  c.cy = (kHeight - 1) / 2.0;
  return c;
}

// The noiseless depth [mm] at pixel i: a plane tilted along u and v, 780 to 830 mm.
double TrueMm(std::size_t i) {
  const double u = static_cast<double>(i % kWidth), v = static_cast<double>(i / kWidth);
  return 780.0 + 0.35 * u + 0.2 * v;
}

std::vector<DepthImage> NoisyFrames(int count, unsigned seed, double dropout = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, kNoiseMm);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<DepthImage> frames(static_cast<std::size_t>(count));
  for (DepthImage& f : frames) {
    f.width = kWidth;
    f.height = kHeight;
    f.data.resize(static_cast<std::size_t>(kWidth) * kHeight);
    for (std::size_t i = 0; i < f.data.size(); ++i) {
      const double reading = TrueMm(i) + noise(rng);
      f.data[i] = unit(rng) < dropout ? 0 : static_cast<std::uint16_t>(std::lround(reading));
    }
  }
  return frames;
}

struct Errors {
  double mean_mm = 0.0, rms_mm = 0.0;
  std::size_t pixels = 0;
};

Errors AgainstTruth(const DepthMap& map) {
  Errors e;
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < map.z.size(); ++i) {
    if (std::isnan(map.z[i])) continue;
    const double error = map.z[i] * 1e3 - TrueMm(i);
    sum += error;
    sum2 += error * error;
    ++e.pixels;
  }
  e.mean_mm = sum / static_cast<double>(e.pixels);
  e.rms_mm = std::sqrt(sum2 / static_cast<double>(e.pixels));
  return e;
}

// RMS and mean of the difference between two maps over the pixels both have [mm].
std::pair<double, double> Difference(const DepthMap& a, const DepthMap& b) {
  double sum = 0.0, sum2 = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.z.size(); ++i) {
    if (std::isnan(a.z[i]) || std::isnan(b.z[i])) continue;
    const double d = (a.z[i] - b.z[i]) * 1e3;
    sum += d;
    sum2 += d * d;
    ++n;
  }
  return {sum / static_cast<double>(n), std::sqrt(sum2 / static_cast<double>(n))};
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

TEST(DepthFusion, OneFrameIsTheFrameItself) {
  const CameraIntrinsics camera = SmallCamera();
  const std::vector<DepthImage> frames = NoisyFrames(1, 1);
  const FusedDepth fused = FuseDepthFrames(frames, camera, {});
  const DepthMap direct = ToDepthMap(frames[0], camera);
  EXPECT_EQ(fused.depth.z, direct.z);
  EXPECT_TRUE(fused.depth.sigma.empty());
  EXPECT_EQ(fused.depth.frames, 1);
  EXPECT_EQ(fused.stats.pixels, kWidth * kHeight);
}

TEST(DepthFusion, SixteenFramesDivideTheNoiseByFourAndReportIt) {
  const CameraIntrinsics camera = SmallCamera();
  const Errors one = AgainstTruth(ToDepthMap(NoisyFrames(1, 2)[0], camera));
  const FusedDepth fused = FuseDepthFrames(NoisyFrames(16, 2), camera, {});
  const Errors many = AgainstTruth(fused.depth);
  std::printf("one frame RMS %.3f mm, 16 frames RMS %.3f mm (mean %.3f), median sigma %.3f mm, spread %.3f mm\n",
              one.rms_mm, many.rms_mm, many.mean_mm, fused.stats.median_sigma_m * 1e3,
              fused.stats.median_spread_m * 1e3);
  EXPECT_NEAR(one.rms_mm, 2.0, 0.15);
  // sqrt(16) = 4, less what the outlier rule costs (k = 4 on a robust std from 16 readings: 2 %).
  EXPECT_NEAR(many.rms_mm, 2.0 / 4.0, 0.04);
  EXPECT_LT(std::abs(many.mean_mm), 0.03);
  EXPECT_GE(fused.stats.pixels, kWidth * kHeight * 99 / 100);
  // The reported sigma is the fused depth's own error, the spread one reading's.
  EXPECT_NEAR(fused.stats.median_sigma_m * 1e3, many.rms_mm, 0.1 * many.rms_mm);
  EXPECT_NEAR(fused.stats.median_spread_m * 1e3, kNoiseMm, 0.15 * kNoiseMm);
  EXPECT_TRUE(fused.stats.rejected_frames.empty());
  ASSERT_EQ(fused.depth.sigma.size(), fused.depth.z.size());
  EXPECT_EQ(fused.depth.frames, 16);
}

TEST(DepthFusion, AFrameWithABurstOfFlyingPixelsDoesNotMoveTheSurface) {
  const CameraIntrinsics camera = SmallCamera();
  std::vector<DepthImage> frames = NoisyFrames(16, 3);
  const FusedDepth clean = FuseDepthFrames(frames, camera, {});
  // A tenth of frame 7's pixels read anything between 0.5 and 4 m (multipath, a flying burst).
  std::mt19937 rng(30);
  std::uniform_int_distribution<int> wild(500, 4000);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (auto& d : frames[7].data) {
    if (unit(rng) < 0.1) d = static_cast<std::uint16_t>(wild(rng));
  }
  const FusedDepth burst = FuseDepthFrames(frames, camera, {});
  const auto [mean, rms] = Difference(burst.depth, clean.depth);
  std::printf("burst: shift %.4f mm, RMS %.3f mm, %lld readings rejected\n", mean, rms, burst.stats.readings_rejected);
  EXPECT_LT(std::abs(mean), 0.02);
  EXPECT_LT(rms, 0.2);
  EXPECT_GE(burst.stats.readings_rejected, kWidth * kHeight / 12);
  EXPECT_LT(AgainstTruth(burst.depth).rms_mm, 0.6);
}

TEST(DepthFusion, AFrameFromAMovedCameraIsDroppedWhole) {
  const CameraIntrinsics camera = SmallCamera();
  std::vector<DepthImage> frames = NoisyFrames(16, 4);
  const FusedDepth clean = FuseDepthFrames(frames, camera, {});
  for (auto& d : frames[11].data) d = static_cast<std::uint16_t>(d + 5);  // 5 mm nearer the wall behind
  const FusedDepth moved = FuseDepthFrames(frames, camera, {});
  EXPECT_EQ(moved.stats.rejected_frames, std::vector<int>{11});
  EXPECT_EQ(moved.depth.frames, 15);
  const auto [mean, rms] = Difference(moved.depth, clean.depth);
  std::printf("moved frame: shift %.4f mm, RMS %.3f mm\n", mean, rms);
  EXPECT_LT(std::abs(mean), 0.02);
  EXPECT_LT(rms, 0.2);
  // Kept, the frame would have moved the surface by 5 / 16 mm.
  EXPECT_TRUE(clean.stats.rejected_frames.empty());
}

TEST(DepthFusion, DropoutsAreFilledFromTheFramesThatRead) {
  const CameraIntrinsics camera = SmallCamera();
  // 30 % of the readings lost at random: a single frame has 70 % of the pixels.
  const FusedDepth fused = FuseDepthFrames(NoisyFrames(16, 5, 0.3), camera, {});
  EXPECT_GE(fused.stats.pixels, kWidth * kHeight * 999 / 1000);
  EXPECT_GT(fused.stats.filled, kWidth * kHeight * 9 / 10);
  // About 11 readings a pixel: sigma 2 / sqrt(11) = 0.6 mm.
  EXPECT_LT(AgainstTruth(fused.depth).rms_mm, 0.7);
}

TEST(DepthFusion, AReadingThatComesAndGoesAndAMixedPixelAreLeftOut) {
  const CameraIntrinsics camera = SmallCamera();
  std::vector<DepthImage> frames = NoisyFrames(16, 6);
  const std::size_t sporadic = 10 * kWidth + 10, mixed = 40 * kWidth + 50;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (f >= 3) frames[f].data[sporadic] = 0;                                   // read in 3 of 16 frames
    frames[f].data[mixed] = static_cast<std::uint16_t>(f % 2 == 0 ? 800 : 880);  // fore- and background
  }
  const FusedDepth fused = FuseDepthFrames(frames, camera, {});
  EXPECT_TRUE(std::isnan(fused.depth.z[sporadic]));
  EXPECT_TRUE(std::isnan(fused.depth.z[mixed]));
  EXPECT_TRUE(std::isnan(fused.depth.sigma[mixed]));
  EXPECT_EQ(fused.stats.left_out_sparse, 1);
  EXPECT_EQ(fused.stats.left_out_spread, 1);
  // Four readings of 16 is enough (min_reading_fraction 0.25).
  for (std::size_t f = 4; f < frames.size(); ++f) frames[f].data[sporadic] = 0;
  frames[3].data[sporadic] = frames[0].data[sporadic];
  EXPECT_FALSE(std::isnan(FuseDepthFrames(frames, camera, {}).depth.z[sporadic]));
}

TEST(DepthFusion, SigmaFollowsEachPixelsOwnNoise) {
  const CameraIntrinsics camera = SmallCamera();
  std::vector<DepthImage> frames = NoisyFrames(16, 7);
  // The right half reads with twice the noise: add an independent 2 sqrt(3) mm to make 4 mm.
  std::mt19937 rng(70);
  std::normal_distribution<double> extra(0.0, std::sqrt(16.0 - 4.0));
  for (DepthImage& f : frames) {
    for (std::size_t i = 0; i < f.data.size(); ++i) {
      if (static_cast<int>(i % kWidth) >= kWidth / 2) f.data[i] = static_cast<std::uint16_t>(std::lround(f.data[i] + extra(rng)));
    }
  }
  const FusedDepth fused = FuseDepthFrames(frames, camera, {});
  std::vector<double> left, right;
  for (std::size_t i = 0; i < fused.depth.sigma.size(); ++i) {
    if (std::isnan(fused.depth.sigma[i])) continue;
    (static_cast<int>(i % kWidth) < kWidth / 2 ? left : right).push_back(fused.depth.sigma[i] * 1e3);
  }
  EXPECT_NEAR(Median(left), 0.5, 0.08);
  EXPECT_NEAR(Median(right), 1.0, 0.15);
}

TEST(DepthFusion, RefusesNoFrameAMismatchedFrameAndBadOptionsNamingThem) {
  const CameraIntrinsics camera = SmallCamera();
  test::ExpectInputError([&] { FuseDepthFrames({}, camera, {}, "capture x"); }, "capture x", "no depth frame");
  std::vector<DepthImage> frames = NoisyFrames(3, 8);
  frames[2].width = kWidth - 1;
  test::ExpectInputError([&] { FuseDepthFrames(frames, camera, {}, "capture x"); }, "capture x (frame 2)", "depth image");
  DepthFusionOptions bad;
  bad.outlier_sigmas = 0.5;
  test::ExpectInputError([&] { FuseDepthFrames(NoisyFrames(2, 9), camera, bad); }, "fusion.outlier_sigmas", "[1, 100]");
  bad = {};
  bad.min_reading_fraction = std::nan("");
  test::ExpectInputError([&] { bad.Validate(); }, "fusion.min_reading_fraction", "[0, 1]");
  bad = {};
  bad.max_spread_ratio = 0.9;
  test::ExpectInputError([&] { bad.Validate(); }, "fusion.max_spread_ratio", ">= 1");
}

// Every field by structured binding: a new one stops this compiling until it is in the JSON.
TEST(DepthFusion, OptionsJsonHoldsEveryField) {
  DepthFusionOptions o;
  auto& [outlier_sigmas, min_reading_fraction, max_spread_ratio] = o;
  std::tie(outlier_sigmas, min_reading_fraction, max_spread_ratio) = std::make_tuple(4.5, 0.3, 5.0);
  const nlohmann::json expected = {{"outlier_sigmas", 4.5}, {"min_reading_fraction", 0.3}, {"max_spread_ratio", 5.0}};
  EXPECT_EQ(o.ToJson(), expected);
}

}  // namespace
}  // namespace glide
