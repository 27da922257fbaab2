#include "control/force_metrics.h"

#include <algorithm>
#include <cmath>
#include <ostream>

#include <fmt/format.h>

#include "io/atomic_file.h"
#include "io/error.h"

namespace glide::control {

ForceMetrics ComputeForceMetrics(const std::vector<SimulationTick>& log, const MetricsOptions& options) {
  if (log.empty()) throw InputError("force metrics: the force log is empty");
  if (!(options.contact_threshold > 0.0) || !(options.transient >= 0.0) || !(options.settle_band > 0.0)) {
    throw InputError("force metrics: contact_threshold and settle_band must be > 0 and transient >= 0");
  }
  ForceMetrics m;
  m.ticks = log.size();
  std::size_t first = log.size();
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log[i].f_true >= options.contact_threshold) {
      first = i;
      break;
    }
  }
  if (first == log.size()) return m;  // no contact: every statistic is over zero ticks
  m.contact = true;
  m.contact_time_s = log[first].t;
  m.contact_samples = log.size() - first;

  double sum = 0.0;
  double sum_sq = 0.0;
  double max_abs = 0.0;
  double overshoot = 0.0;
  std::size_t last_outside = first;
  bool ever_outside = false;
  for (std::size_t i = first; i < log.size(); ++i) {
    const double error = log[i].f_true - log[i].f_desired;
    overshoot = std::max(overshoot, error);
    if (std::abs(error) > options.settle_band) {
      last_outside = i;
      ever_outside = true;
    }
    if (log[i].t - m.contact_time_s < options.transient) continue;
    sum += log[i].f_true;
    sum_sq += error * error;
    max_abs = std::max(max_abs, std::abs(error));
    ++m.samples;
  }
  m.contact_overshoot_N = overshoot;
  if (m.samples > 0) {
    m.force_mean_N = sum / static_cast<double>(m.samples);
    m.force_rms_error_N = std::sqrt(sum_sq / static_cast<double>(m.samples));
    m.force_max_abs_error_N = max_abs;
  }
  if (!ever_outside) {
    m.settle_time_s = 0.0;
  } else if (last_outside + 1 < log.size()) {
    m.settle_time_s = log[last_outside + 1].t - m.contact_time_s;
  } else {
    m.settle_time_s = -1.0;  // still outside the band at the end
  }
  return m;
}

nlohmann::json MetricsJson(const ForceMetrics& m) {
  return {{"ticks", m.ticks},
          {"contact", m.contact},
          {"contact_time_s", m.contact_time_s},
          {"contact_samples", m.contact_samples},
          {"contact_overshoot_N", m.contact_overshoot_N},
          {"settle_time_s", m.settle_time_s},
          {"samples", m.samples},
          {"force_mean_N", m.force_mean_N},
          {"force_rms_error_N", m.force_rms_error_N},
          {"force_max_abs_error_N", m.force_max_abs_error_N}};
}

std::string NullMetricsReason(const ForceMetrics& m, const MetricsOptions& options) {
  if (m.HasSteadyState()) return "";
  if (!m.contact) {
    return fmt::format("no contact (the true force never reached {} N in {} ticks): force metrics are null",
                       options.contact_threshold, m.ticks);
  }
  return fmt::format(
      "no samples after the transient ({} s from contact at t = {:.3f} s; {} ticks in contact): force metrics are null",
      options.transient, m.contact_time_s, m.contact_samples);
}

void WriteForceLogCsv(const std::filesystem::path& path, const std::vector<SimulationTick>& log) {
  WriteFileAtomically(path, [&](std::ostream& out) {
    out << "t,x,y,z,f_measured,f_true,f_desired,status,penetration\n";
    for (const SimulationTick& s : log) {
      out << fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.6g},{:.6g},{:.6g},{},{:.6g}\n", s.t, s.position.x(),
                         s.position.y(), s.position.z(), s.f_measured, s.f_true, s.f_desired, StatusName(s.status),
                         s.penetration);
    }
  });
}

std::filesystem::path ForceReportPath(const std::filesystem::path& csv_path) {
  std::filesystem::path out = csv_path;
  out.replace_extension(".json");
  return out;
}

}  // namespace glide::control
