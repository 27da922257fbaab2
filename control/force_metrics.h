#pragma once
// Force-tracking metrics of a simulated run (on the TRUE force) and the force log files:
// FORCE.csv `t,x,y,z,f_measured,f_true,f_desired,status,penetration` and FORCE.json.

#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "control/contact_simulation.h"

namespace glide::control {

struct MetricsOptions {
  double contact_threshold = 1.0;  // [N] true force at which contact counts as made
  double transient = 0.5;          // [s] after first contact, excluded from mean / RMS / max error
  double settle_band = 1.5;        // [N] |f_true - f_desired| band for the settle time (the paper's +/-1.5 N)
};

// Every statistic is computed over one of three counts, and a statistic over zero ticks is
// NaN (null in JSON), never 0: a metric over nothing must not read as perfect. NaN fails
// every threshold (report::MetricRow::Pass).
struct ForceMetrics {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

  std::size_t ticks = 0;                // ticks in the log: what `contact` and `contact_time_s` are over
  bool contact = false;                 // did the true force ever reach the contact threshold
  double contact_time_s = kNaN;         // first tick with f_true >= threshold [s]; NaN without contact
  std::size_t contact_samples = 0;      // ticks from first contact on: what overshoot and settle time are over
  double contact_overshoot_N = kNaN;    // max(f_true - f_desired, 0) from first contact on [N]
  double settle_time_s = kNaN;          // from first contact until f_true stays within the band [s]; -1 never
  std::size_t samples = 0;              // ticks from the transient's end on: what mean, RMS and max are over
  double force_mean_N = kNaN;           // mean true force after the transient [N]
  double force_rms_error_N = kNaN;      // RMS of f_true - f_desired after the transient [N]
  double force_max_abs_error_N = kNaN;  // max |f_true - f_desired| after the transient [N]

  /// The after-transient statistics exist (samples > 0); false whenever they are NaN.
  [[nodiscard]] bool HasSteadyState() const noexcept { return samples > 0; }
};

/// @throws InputError if the log is empty or an option is negative.
ForceMetrics ComputeForceMetrics(const std::vector<SimulationTick>& log, const MetricsOptions& options = {});

/// The metrics as the JSON object documented in docs/method.md (keys with units; NaN is
/// written as null).
nlohmann::json MetricsJson(const ForceMetrics& metrics);

/// Why the after-transient statistics are null, in one line for the CLI ("no samples after
/// the transient: force metrics are null", saying also when contact was never made); empty
/// when they exist.
std::string NullMetricsReason(const ForceMetrics& metrics, const MetricsOptions& options = {});

/// Writes FORCE.csv atomically. @throws Error naming the path.
void WriteForceLogCsv(const std::filesystem::path& path, const std::vector<SimulationTick>& log);

/// `FORCE.csv` -> `FORCE.json` (same folder and stem).
std::filesystem::path ForceReportPath(const std::filesystem::path& csv_path);

}  // namespace glide::control
