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
// Interquartile range of a unit normal: 2 Phi^-1(3/4). The robust std of a pixel's readings is
// their IQR / 1.349: as robust as the MAD (a quarter of the readings may be anything) and
// read off the same sort as the median.
constexpr double kIqrOfUnitNormal = 1.3490;
// Median absolute deviation to standard deviation for normal noise: 1 / Phi^-1(3/4).
constexpr double kMadToSigma = 1.4826;
// A pixel's robust std is at least one depth unit: with all readings equal (MAD 0) a reading
// one unit off would otherwise be an outlier.
constexpr double kMinRobustSigmaUnits = 1.0;
// The spread of readings that round to one unit is at least the quantisation's 1/sqrt(12).
const double kQuantisationSigmaUnits = 1.0 / std::sqrt(12.0);
// Frame offsets and the frame-wide medians: every 4th pixel estimates them (a frame's offset then rests on some 50,000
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

// Pixels are fused a block at a time: each reading row of the block is a short array of
// floats, so the sorting network's compare-exchanges are vector min/max over the block's
// pixels (the compiler vectorises them) instead of a data-dependent insertion sort per pixel.
constexpr int kBlock = 16;
// Up to this many frames sort by network (Batcher's odd-even merge sort: 543 compare-exchanges
// for 64); more sort each pixel with std::sort.
constexpr int kMaxNetworkFrames = 64;
constexpr float kPad = std::numeric_limits<float>::infinity();  // no reading: sorts last

// Batcher's odd-even merge sort on `size` = 2^p inputs: its compare-exchange pairs, in order.
std::vector<std::pair<int, int>> SortingNetwork(int size) {
  std::vector<std::pair<int, int>> pairs;
  for (int p = 1; p < size; p <<= 1) {
    for (int k = p; k >= 1; k >>= 1) {
      for (int j = k % p; j + k < size; j += 2 * k) {
        for (int i = 0; i < std::min(k, size - j - k); ++i) {
          if ((i + j) / (2 * p) == (i + j + k) / (2 * p)) pairs.emplace_back(i + j, i + j + k);
        }
      }
    }
  }
  return pairs;
}

// The order statistics of a block of pixels' readings: for pixel j of the block, its n_j
// readings sorted, their median and robust std max(IQR / 1.349, 1 unit), in depth units.
class BlockStats {
 public:
  explicit BlockStats(int frames) : frames_(frames) {
    rows_ = 2;
    while (rows_ < frames) rows_ <<= 1;
    if (rows_ <= kMaxNetworkFrames) network_ = SortingNetwork(rows_);
    v_.resize(static_cast<std::size_t>(rows_) * kBlock);
  }

  /// Pixels first + j * stride, j < count <= kBlock, of `frames` (frames_ of them).
  void Compute(const std::vector<const std::uint16_t*>& frames, std::size_t first, std::size_t stride, int count) {
    for (int j = 0; j < kBlock; ++j) n_[j] = 0;
    for (int k = 0; k < rows_; ++k) {
      float* row = Row(v_, k);
      if (k >= frames_) {
        std::fill(row, row + kBlock, kPad);
        continue;
      }
      const std::uint16_t* frame = frames[static_cast<std::size_t>(k)] + first;
      for (int j = 0; j < kBlock; ++j) {
        const std::uint16_t d = j < count ? frame[static_cast<std::size_t>(j) * stride] : 0;
        row[j] = d == 0 ? kPad : static_cast<float>(d);
        n_[j] += d == 0 ? 0 : 1;
      }
    }
    Sort(v_);
    for (int j = 0; j < kBlock; ++j) {
      const int n = n_[j];
      if (n == 0) continue;
      median_[j] = static_cast<float>(ColumnQuantile(j, n, 0.5));
      const double iqr = ColumnQuantile(j, n, 0.75) - ColumnQuantile(j, n, 0.25);
      sigma_[j] = static_cast<float>(std::max(iqr / kIqrOfUnitNormal, kMinRobustSigmaUnits));
    }
  }

  [[nodiscard]] int readings(int j) const { return n_[j]; }
  [[nodiscard]] double median(int j) const { return median_[j]; }
  [[nodiscard]] double robust_sigma(int j) const { return sigma_[j]; }

  /// Over each pixel's readings within limit[j] of its median: how many, and the sum and sum
  /// of squares of r - median (about the median: no cancellation; exact in float, since the
  /// readings are integers and the median a half-integer).
  void TrimmedSums(const float* limit, int* used, double* sum, double* sum2) const {
    float s[kBlock] = {}, s2[kBlock] = {};
    int u[kBlock] = {};
    for (int k = 0; k < rows_; ++k) {
      const float* row = Row(v_, k);
      for (int j = 0; j < kBlock; ++j) {
        const float x = row[j] - median_[j];
        const bool in = k < n_[j] && std::abs(x) <= limit[j];
        s[j] += in ? x : 0.0F;
        s2[j] += in ? x * x : 0.0F;
        u[j] += in ? 1 : 0;
      }
    }
    for (int j = 0; j < kBlock; ++j) {
      used[j] = u[j];
      sum[j] = s[j];
      sum2[j] = s2[j];
    }
  }

 private:
  float* Row(std::vector<float>& m, int k) const { return m.data() + static_cast<std::size_t>(k) * kBlock; }
  const float* Row(const std::vector<float>& m, int k) const { return m.data() + static_cast<std::size_t>(k) * kBlock; }

  // The q-quantile of pixel j's n sorted readings, interpolated between order statistics
  // (R's type 7: position q (n - 1)).
  double ColumnQuantile(int j, int n, double q) const {
    const double position = q * (n - 1);
    const int below = static_cast<int>(position);
    const double t = position - below;
    const double lo = Row(v_, below)[j];
    return t == 0.0 ? lo : lo + t * (Row(v_, below + 1)[j] - lo);
  }

  // Sorts every column of `m` (rows_ readings of one pixel) ascending.
  void Sort(std::vector<float>& m) const {  // m is v_
    if (!network_.empty()) {
      for (const auto& [a, b] : network_) {
        float* __restrict x = Row(m, a);  // a != b: distinct rows
        float* __restrict y = Row(m, b);
        for (int j = 0; j < kBlock; ++j) {
          const float lo = std::min(x[j], y[j]), hi = std::max(x[j], y[j]);
          x[j] = lo;
          y[j] = hi;
        }
      }
      return;
    }
    std::vector<float> column(static_cast<std::size_t>(rows_));
    for (int j = 0; j < kBlock; ++j) {
      for (int k = 0; k < rows_; ++k) column[static_cast<std::size_t>(k)] = Row(m, k)[j];
      std::sort(column.begin(), column.end());
      for (int k = 0; k < rows_; ++k) Row(m, k)[j] = column[static_cast<std::size_t>(k)];
    }
  }

  int frames_ = 0, rows_ = 0;
  std::vector<std::pair<int, int>> network_;
  std::vector<float> v_;  // rows_ x kBlock, row-major: row k holds every pixel's k-th reading
  int n_[kBlock] = {};
  float median_[kBlock] = {}, sigma_[kBlock] = {};
};

// The median of `values` (reordered): nth_element, O(n), for the frame-wide medians.
template <class T>
double MedianOf(std::vector<T> values) {
  if (values.empty()) return kNaN;
  const auto upper = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), upper, values.end());
  if (values.size() % 2 == 1) return static_cast<double>(*upper);
  return 0.5 * (static_cast<double>(*std::max_element(values.begin(), upper)) + static_cast<double>(*upper));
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
  std::vector<long long> count_of(frames.size(), 0);
  std::vector<float> pixel_sigma;
  pixel_sigma.reserve(n_pixels / kOffsetStride + 1);
  std::vector<const std::uint16_t*> data;
  for (const DepthImage& frame : frames) data.push_back(frame.data.data());
  BlockStats block(n_frames);
  const std::size_t span = static_cast<std::size_t>(kBlock) * kOffsetStride;
  for (std::size_t first = 0; first < n_pixels; first += span) {
    const auto count = static_cast<int>(std::min<std::size_t>(kBlock, (n_pixels - first + kOffsetStride - 1) / kOffsetStride));
    block.Compute(data, first, kOffsetStride, count);
    for (int j = 0; j < count; ++j) {
      if (block.readings(j) < min_readings) continue;
      const double m = block.median(j), s = block.robust_sigma(j);
      pixel_sigma.push_back(static_cast<float>(s));
      const std::size_t i = first + static_cast<std::size_t>(j) * kOffsetStride;
      for (int f = 0; f < n_frames; ++f) {
        const std::uint16_t d = data[static_cast<std::size_t>(f)][i];
        const double dev = d - m;
        if (d == 0 || std::abs(dev) > kOffsetClipSigmas * s) continue;
        sum[static_cast<std::size_t>(f)] += dev;
        ++count_of[static_cast<std::size_t>(f)];
      }
    }
  }
  if (pixel_sigma.empty()) return keep;
  std::vector<double> offsets;
  std::vector<int> measured;
  for (int f = 0; f < n_frames; ++f) {
    if (count_of[static_cast<std::size_t>(f)] == 0) continue;
    offsets.push_back(sum[static_cast<std::size_t>(f)] / static_cast<double>(count_of[static_cast<std::size_t>(f)]));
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
  const double scale = camera.depth_scale;
  BlockStats block(n_kept);
  float limit[kBlock];
  int used[kBlock];
  double sum[kBlock], sum2[kBlock];
  for (std::size_t first = 0; first < n_pixels; first += kBlock) {
    const auto count = static_cast<int>(std::min<std::size_t>(kBlock, n_pixels - first));
    block.Compute(kept, first, 1, count);
    for (int j = 0; j < kBlock; ++j) limit[j] = static_cast<float>(options.outlier_sigmas * block.robust_sigma(j));
    block.TrimmedSums(limit, used, sum, sum2);
    for (int j = 0; j < count; ++j) {
      const int n = block.readings(j);
      if (n == 0) continue;
      if (n < min_readings || used[j] < min_readings) {
        ++stats.left_out_sparse;
        continue;
      }
      stats.readings_rejected += n - used[j];
      const double mean_dev = sum[j] / used[j];
      const double variance =
          used[j] > 1 ? std::max(0.0, (sum2[j] - used[j] * mean_dev * mean_dev) / (used[j] - 1)) : 0.0;
      const double spread_units = std::max(std::sqrt(variance), kQuantisationSigmaUnits);
      const std::size_t i = first + static_cast<std::size_t>(j);
      map.z[i] = (block.median(j) + mean_dev) * scale + camera.depth_offset_m;
      spread[i] = static_cast<float>(spread_units * scale);
      map.sigma[i] = static_cast<float>(spread_units * scale / std::sqrt(static_cast<double>(used[j])));
      if (used[j] < n_kept) ++stats.filled;
    }
  }
  // The frame-wide medians from every 4th pixel: a threshold and a figure, not per-pixel values.
  std::vector<float> spreads;
  spreads.reserve(n_pixels / kOffsetStride + 1);
  for (std::size_t i = 0; i < n_pixels; i += kOffsetStride) {
    if (!std::isnan(spread[i])) spreads.push_back(spread[i]);
  }
  stats.median_spread_m = MedianOf(std::move(spreads));
  const double max_spread = options.max_spread_ratio * stats.median_spread_m;
  std::vector<float> sigmas;
  sigmas.reserve(n_pixels / kOffsetStride + 1);
  for (std::size_t i = 0; i < n_pixels; ++i) {
    if (std::isnan(spread[i])) continue;
    if (spread[i] > max_spread) {
      map.z[i] = kNaN;
      map.sigma[i] = std::numeric_limits<float>::quiet_NaN();
      ++stats.left_out_spread;
      continue;
    }
    ++stats.pixels;
    if (i % kOffsetStride == 0) sigmas.push_back(map.sigma[i]);
  }
  stats.median_sigma_m = MedianOf(std::move(sigmas));
  if (std::isnan(stats.median_spread_m)) stats.median_spread_m = 0.0;
  if (std::isnan(stats.median_sigma_m)) stats.median_sigma_m = 0.0;
  return out;
}

}  // namespace glide
