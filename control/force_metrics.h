#pragma once
// Force-tracking metrics of a simulated run (on the TRUE force) and the force log files:
// FORCE.csv `t,x,y,z,f_measured,f_true,f_desired,status,penetration` and FORCE.json.

#include <filesystem>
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

struct ForceMetrics {
  bool contact = false;             // did the true force ever reach the contact threshold
  double contact_time_s = 0.0;      // first tick with f_true >= threshold [s]
  double force_mean_N = 0.0;        // mean true force after the transient [N]
  double force_rms_error_N = 0.0;   // RMS of f_true - f_desired after the transient [N]
  double force_max_abs_error_N = 0.0;  // max |f_true - f_desired| after the transient [N]
  double contact_overshoot_N = 0.0;    // max(f_true - f_desired, 0) from first contact on [N]
  double settle_time_s = 0.0;       // from first contact until f_true stays within the band [s]; -1 never
  std::size_t samples = 0;          // ticks after the transient
};

/// @throws InputError if the log is empty or an option is negative.
ForceMetrics ComputeForceMetrics(const std::vector<SimulationTick>& log, const MetricsOptions& options = {});

/// The metrics as the JSON object documented in docs/method.md (keys with units).
nlohmann::json MetricsJson(const ForceMetrics& metrics);

/// Writes FORCE.csv atomically. @throws Error naming the path.
void WriteForceLogCsv(const std::filesystem::path& path, const std::vector<SimulationTick>& log);

/// `FORCE.csv` -> `FORCE.json` (same folder and stem).
std::filesystem::path ForceReportPath(const std::filesystem::path& csv_path);

}  // namespace glide::control
