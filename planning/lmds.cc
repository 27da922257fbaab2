#include "planning/lmds.h"

#include <algorithm>
#include <cmath>

#include <cmath>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {
namespace {

void RequirePositive(double value, const char* name, const char* unit) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw InputError(fmt::format("LmdsOptions.{} must be a positive finite number [{}], got {}", name, unit, value));
  }
}

void RequireNonNegative(double value, const char* name, const char* unit) {
  if (!std::isfinite(value) || value < 0.0) {
    throw InputError(fmt::format("LmdsOptions.{} must be a finite number >= 0 [{}], got {}", name, unit, value));
  }
}

}  // namespace

void ValidateLmdsOptions(const LmdsOptions& options) {
  RequirePositive(options.kappa, "kappa", "m/s");
  RequirePositive(options.v, "v", "1/m");
  RequirePositive(options.taper_radius, "taper_radius", "m");
  RequireNonNegative(options.tool_radius, "tool_radius", "m");
  RequireNonNegative(options.contact_gain, "contact_gain", "1/s");
  RequirePositive(options.contact_band, "contact_band", "m");
  RequireNonNegative(options.singular_radius, "singular_radius", "m");
  RequirePositive(options.max_target_offset, "max_target_offset", "m");
  RequirePositive(options.projection_tolerance, "projection_tolerance", "m");
  RequireNonNegative(options.landing_speed, "landing_speed", "m/s");
  RequireNonNegative(options.landing_band, "landing_band", "m");
  RequireNonNegative(options.landing_rate, "landing_rate", "1/s");
  RequireNonNegative(options.feed, "feed", "m/s");
  if (options.projection_iterations < 1 || options.projection_iterations > 1000) {
    throw InputError(
        fmt::format("LmdsOptions.projection_iterations must be in [1, 1000], got {}", options.projection_iterations));
  }
}

double LandingBand(double heldout_rms_m) {
  constexpr double kUnknown = 0.001, kMin = 0.0005, kMax = 0.005;
  return std::isfinite(heldout_rms_m) ? std::clamp(heldout_rms_m, kMin, kMax) : kUnknown;
}

}  // namespace glide
