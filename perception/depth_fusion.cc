// FuseDepthFrames: N depth frames of a still view to one depth map with per-pixel sigma
// (the steps are specified in depth_fusion.h). Readings stay in depth units until the end.

#include "perception/depth_fusion.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>

#include "io/error.h"

namespace glide {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Median absolute deviation to standard deviation for normal noise: 1 / Phi^-1(3/4).
constexpr double kMadToSigma = 1.4826;
// A pixel's robust std is at least one depth unit: with all readings equal (MAD 0) a reading
// one unit off would otherwise be an outlier.
constexpr double kMinRobustSigmaUnits = 1.0;
// The spread of readings that round to one unit is at least the quantisation's 1/sqrt(12).
const double kQuantisationSigmaUnits = 1.0 / std::sqrt(12.0);
// Frame offsets: every 4th pixel estimates them (a frame's offset then rests on some 50,000
// readings of a 512 x 424 frame, so its own error is about the noise / 220).
constexpr int kOffsetStride = 4;
// A frame moved when its offset departs from the median offset by more than this many robust
// std of the offsets, and by more than this share of the readings' noise (below that a
// frame's offset moves the fused mean by less than noise / (10 N): nothing to gain).
constexpr double kOffsetSpreads = 4.0;
constexpr double kOffsetNoiseShare = 0.1;
// Readings farther than this many robust std from their pixel's median do not count toward
// a frame's offset (edges and flying pixels would dominate a plain mean).
constexpr double kOffsetClipSigmas = 3.0;

template <class T>
double SortedMedian(const T* v, int n) {
  return n % 2 == 1 ? static_cast<double>(v[n / 2]) : 0.5 * (static_cast<double>(v[n / 2 - 1]) + v[n / 2]);
}

// Median of |v_i - m| over sorted v[0..n), m its median: the deviations come out in
// ascending order by walking outward from the middle, so no second sort.
template <class T>
double SortedMad(const T* v, int n, double m) {
  int hi = static_cast<int>(std::upper_bound(v, v + n, m) - v);  // first > m
  int lo = hi - 1;                                                // last <= m
  const int want_hi = n / 2;                                      // 0-based rank of the upper median
  const int want_lo = (n - 1) / 2;
  double lower = 0.0, result = 0.0;
  for (int rank = 0; rank <= want_hi; ++rank) {
    double d;
    if (lo >= 0 && (hi >= n || m - v[lo] <= v[hi] - m)) {
      d = m - v[lo--];
    } else {
      d = v[hi++] - m;
    }
    if (rank == want_lo) lower = d;
    result = d;
  }
  return 0.5 * (lower + result);
}

template <class T>
void InsertionSort(T* v, int n) {
  for (int i = 1; i < n; ++i) {
    const T x = v[i];
    int j = i - 1;
    for (; j >= 0 && v[j] > x; --j) v[j + 1] = v[j];
    v[j + 1] = x;
  }
}

template <class T>
double MedianOf(std::vector<T> values) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  return SortedMedian(values.data(), static_cast<int>(values.size()));
}

void CheckFrames(const std::vector<DepthImage>& frames, const CameraIntrinsics& camera, const std::string& what) {
  if (frames.empty()) throw InputError(fmt::format("{}: no depth frame to fuse", what));
  for (std::size_t f = 0; f < frames.size(); ++f) {
    ValidateDepthAgainstCamera(frames[f], camera, fmt::format("{} (frame {})", what, f));
  }
}

// Step 1: which frames moved. Returns one flag per frame (1: keep).
std::vector<std::uint8_t> KeptFrames(const std::vector<DepthImage>& frames, DepthFusionStats& stats) {
  const int n_frames = static_cast<int>(frames.size());
  std::vector<std::uint8_t> keep(frames.size(), 1);
  if (n_frames < 3) return keep;  // with two frames neither can be told to be the one that moved
  const std::size_t n_pixels = frames.front().data.size();
  const int min_readings = std::max(3, (n_frames + 1) / 2);
  std::vector<double> sum(frames.size(), 0.0);
  std::vector<long long> count(frames.size(), 0);
  std::vector<float> pixel_sigma;
  pixel_sigma.reserve(n_pixels / kOffsetStride + 1);
  std::vector<std::uint16_t> r(frames.size());
  for (std::size_t i = 0; i < n_pixels; i += kOffsetStride) {
    int n = 0;
    for (int f = 0; f < n_frames; ++f) {
      const std::uint16_t d = frames[static_cast<std::size_t>(f)].data[i];
      if (d != 0) r[static_cast<std::size_t>(n++)] = d;
    }
    if (n < min_readings) continue;
    InsertionSort(r.data(), n);
    const double m = SortedMedian(r.data(), n);
    const double s = std::max(kMadToSigma * SortedMad(r.data(), n, m), kMinRobustSigmaUnits);
    pixel_sigma.push_back(static_cast<float>(s));
    for (int f = 0; f < n_frames; ++f) {
      const std::uint16_t d = frames[static_cast<std::size_t>(f)].data[i];
      const double dev = d - m;
      if (d == 0 || std::abs(dev) > kOffsetClipSigmas * s) continue;
      sum[static_cast<std::size_t>(f)] += dev;
      ++count[static_cast<std::size_t>(f)];
    }
  }
  if (pixel_sigma.empty()) return keep;
  std::vector<double> offsets;
  std::vector<int> measured;
  for (int f = 0; f < n_frames; ++f) {
    if (count[static_cast<std::size_t>(f)] == 0) continue;
    offsets.push_back(sum[static_cast<std::size_t>(f)] / static_cast<double>(count[static_cast<std::size_t>(f)]));
    measured.push_back(f);
  }
  if (offsets.size() < 3) return keep;
  const double centre = MedianOf(offsets);
  std::vector<double> departures(offsets.size());
  for (std::size_t k = 0; k < offsets.size(); ++k) departures[k] = std::abs(offsets[k] - centre);
  const double spread = kMadToSigma * MedianOf(departures);
  const double noise = MedianOf(pixel_sigma);
  const double limit = std::max(kOffsetSpreads * spread, kOffsetNoiseShare * noise);
  for (std::size_t k = 0; k < offsets.size(); ++k) {
    if (departures[k] > limit) {
      keep[static_cast<std::size_t>(measured[k])] = 0;
      stats.rejected_frames.push_back(measured[k]);
    }
  }
  return keep;
}

}  // namespace

void DepthFusionOptions::Validate() const {
  auto check = [](double value, double lo, double hi, const char* name, const char* range) {
    if (!(value >= lo && value <= hi)) {
      throw InputError(fmt::format("perception option fusion.{} = {} is out of range (expected {})", name, value, range));
    }
  };
  check(outlier_sigmas, 1.0, 100.0, "outlier_sigmas", "a number in [1, 100]");
  check(min_reading_fraction, 0.0, 1.0, "min_reading_fraction", "a share in [0, 1]");
  check(max_spread_ratio, 1.0, 1e6, "max_spread_ratio", "a ratio >= 1");
}

nlohmann::json DepthFusionOptions::ToJson() const {
  return {{"outlier_sigmas", outlier_sigmas},
          {"min_reading_fraction", min_reading_fraction},
          {"max_spread_ratio", max_spread_ratio}};
}

nlohmann::json DepthFusionStats::ToJson() const {
  return {{"frames", frames},
          {"rejected_frames", rejected_frames},
          {"pixels", pixels},
          {"filled", filled},
          {"readings_rejected", readings_rejected},
          {"left_out_sparse", left_out_sparse},
          {"left_out_spread", left_out_spread},
          {"median_spread_m", median_spread_m},
          {"median_sigma_m", median_sigma_m}};
}

FusedDepth FuseDepthFrames(const std::vector<DepthImage>& frames, const CameraIntrinsics& camera,
                           const DepthFusionOptions& options, const std::string& what) {
  options.Validate();
  CheckFrames(frames, camera, what);
  FusedDepth out;
  DepthFusionStats& stats = out.stats;
  stats.frames = static_cast<int>(frames.size());
  if (frames.size() == 1) {
    out.depth = ToDepthMap(frames.front(), camera);
    stats.pixels = std::count_if(out.depth.z.begin(), out.depth.z.end(), [](double z) { return z > 0.0; });
    return out;
  }
  const std::vector<std::uint8_t> keep = KeptFrames(frames, stats);
  std::vector<const std::uint16_t*> kept;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    if (keep[f] != 0) kept.push_back(frames[f].data.data());
  }
  const int n_kept = static_cast<int>(kept.size());
  const int min_readings =
      n_kept == 1 ? 1
                  : std::max(2, static_cast<int>(std::ceil(options.min_reading_fraction * n_kept - 1e-9)));
  const std::size_t n_pixels = frames.front().data.size();
  DepthMap& map = out.depth;
  map.width = camera.width;
  map.height = camera.height;
  map.frames = n_kept;
  map.z.assign(n_pixels, kNaN);
  map.sigma.assign(n_pixels, std::numeric_limits<float>::quiet_NaN());
  std::vector<float> spread(n_pixels, std::numeric_limits<float>::quiet_NaN());
  std::vector<std::uint16_t> r(kept.size());
  const double scale = camera.depth_scale;
  for (std::size_t i = 0; i < n_pixels; ++i) {
    int n = 0;
    for (const std::uint16_t* frame : kept) {
      if (frame[i] != 0) r[static_cast<std::size_t>(n++)] = frame[i];
    }
    if (n == 0) continue;
    if (n < min_readings) {
      ++stats.left_out_sparse;
      continue;
    }
    InsertionSort(r.data(), n);
    const double m = SortedMedian(r.data(), n);
    const double limit = options.outlier_sigmas * std::max(kMadToSigma * SortedMad(r.data(), n, m), kMinRobustSigmaUnits);
    double sum = 0.0, sum2 = 0.0;
    int used = 0;
    for (int k = 0; k < n; ++k) {
      const double dev = r[static_cast<std::size_t>(k)] - m;  // about the median: no cancellation
      if (std::abs(dev) > limit) continue;
      sum += dev;
      sum2 += dev * dev;
      ++used;
    }
    stats.readings_rejected += n - used;
    if (used < min_readings) {
      ++stats.left_out_sparse;
      continue;
    }
    const double mean_dev = sum / used;
    const double variance = used > 1 ? std::max(0.0, (sum2 - used * mean_dev * mean_dev) / (used - 1)) : 0.0;
    const double spread_units = std::max(std::sqrt(variance), kQuantisationSigmaUnits);
    map.z[i] = (m + mean_dev) * scale + camera.depth_offset_m;
    spread[i] = static_cast<float>(spread_units * scale);
    map.sigma[i] = static_cast<float>(spread_units * scale / std::sqrt(static_cast<double>(used)));
    if (used < n_kept) ++stats.filled;
  }
  std::vector<float> spreads;
  spreads.reserve(n_pixels);
  for (float s : spread) {
    if (!std::isnan(s)) spreads.push_back(s);
  }
  stats.median_spread_m = MedianOf(spreads);
  const double max_spread = options.max_spread_ratio * stats.median_spread_m;
  std::vector<float> sigmas;
  sigmas.reserve(spreads.size());
  for (std::size_t i = 0; i < n_pixels; ++i) {
    if (std::isnan(spread[i])) continue;
    if (spread[i] > max_spread) {
      map.z[i] = kNaN;
      map.sigma[i] = std::numeric_limits<float>::quiet_NaN();
      ++stats.left_out_spread;
      continue;
    }
    ++stats.pixels;
    sigmas.push_back(map.sigma[i]);
  }
  stats.median_sigma_m = MedianOf(sigmas);
  if (std::isnan(stats.median_spread_m)) stats.median_spread_m = 0.0;
  if (std::isnan(stats.median_sigma_m)) stats.median_sigma_m = 0.0;
  return out;
}

}  // namespace glide
