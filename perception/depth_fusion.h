#pragma once
// Fusion of N depth frames of one still view into one depth map with a per-pixel standard
// deviation (docs/perception.md, "Multi-frame captures"). Per pixel, robustly:
//   1. Frames that moved. A frame's offset is the clipped mean of its readings' departures
//      from the pixels' medians (every 4th pixel); a frame whose offset departs from the frames' median offset
//      by more than max(4 robust std of the offsets, 0.1 x the readings' noise) is dropped
//      whole (a bumped camera, a frame from another pose).
//   2. Outlying readings. Among a pixel's remaining readings r_1..r_n, with median m and
//      robust std s = max(IQR / 1.349, 1 depth unit), a reading with |r - m| > k s is
//      rejected (flying pixels, multipath bursts, a frame's glitch).
//   3. The fused depth is the mean of the kept readings (a trimmed mean: the mean's
//      efficiency, the median's robustness), its spread their sample std (at least the
//      quantisation's 1/sqrt(12) unit) and its sigma = spread / sqrt(n_kept).
//   4. Left out: a pixel with fewer kept readings than max(2, ceil(min_reading_fraction N))
//      (a reading that comes and goes is not a surface), and a pixel whose spread exceeds
//      max_spread_ratio x the median spread of the frame's fused pixels (every 4th) (mixed pixels whose
//      mix changes from frame to frame). Dropouts are filled from the frames that read.

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "io/capture.h"

namespace glide {

struct DepthFusionOptions {
  double outlier_sigmas = 4.0;        // [-] k: readings farther than k robust std from the pixel's median go
  double min_reading_fraction = 0.25; // [-] a pixel needs at least this share of the frames' readings (and 2)
  double max_spread_ratio = 4.0;      // [-] pixels spreading more than this x the median spread are left out

  /// @throws InputError naming the option ("fusion.<field>") and its range.
  void Validate() const;
  /// Every field under its own name.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// What the fusion did, for the stage log and the outputs.
struct DepthFusionStats {
  int frames = 0;                       // frames given
  std::vector<int> rejected_frames;     // 0-based indices of the frames dropped whole (moved)
  long long pixels = 0;                 // pixels with a fused depth
  long long filled = 0;                 // of those, fused from fewer frames than were kept (dropouts filled)
  long long readings_rejected = 0;      // single readings rejected as outliers
  long long left_out_sparse = 0;        // pixels with readings but too few kept
  long long left_out_spread = 0;        // pixels left out for their spread
  double median_spread_m = 0.0;         // [m] median per-pixel spread of the readings (one frame's noise)
  double median_sigma_m = 0.0;          // [m] median per-pixel sigma of the fused depth

  [[nodiscard]] nlohmann::json ToJson() const;
};

struct FusedDepth {
  DepthMap depth;  // frames = the frames kept; sigma per pixel (NaN where no depth)
  DepthFusionStats stats;
};

/// Fuses `frames` (>= 1, all of `camera`'s size) as the header says. One frame is passed
/// through unchanged (ToDepthMap: no sigma). `what` names the input in errors.
/// @throws InputError on no frame, a size mismatch or bad options.
FusedDepth FuseDepthFrames(const std::vector<DepthImage>& frames, const CameraIntrinsics& camera,
                           const DepthFusionOptions& options, const std::string& what = "depth frames");

}  // namespace glide
