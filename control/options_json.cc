#include "control/options_json.h"

#include <optional>
#include <string>
#include <vector>

namespace glide::control {
namespace {

nlohmann::json Array(const Vector6d& v) { return nlohmann::json(std::vector<double>(v.data(), v.data() + v.size())); }

nlohmann::json Optional(const std::optional<double>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json ToJson(const AdmittanceGains& g) {
  return {{"m", Array(g.m)}, {"b", Array(g.b)}, {"k", Array(g.k)}, {"ki", Array(g.ki)}};
}

nlohmann::json ToJson(const PlantModel& p) {
  return {{"environment_stiffness_N_per_m", p.environment_stiffness}, {"robot_lag_s", p.robot_lag},
          {"robot_delay_cycles", p.robot_delay_cycles}, {"stiffness_min_N_per_m", p.stiffness_min},
          {"stiffness_max_N_per_m", p.stiffness_max}};
}

// Lengths in metres, forces in newtons, times in seconds; max_velocity [m/s | rad/s].
nlohmann::json ToJson(const ProtectionOptions& p) {
  return {{"enabled", p.enabled}, {"contact_threshold_N", p.contact_threshold},
          {"soft_force_limit_N", p.soft_force_limit}, {"hard_force_limit_N", p.hard_force_limit},
          {"integral_limit_N", p.integral_limit}, {"integral_zone_N", p.integral_zone},
          {"max_velocity", Array(p.max_velocity)}, {"approach_speed_m_per_s", p.approach_speed},
          {"max_reading_age_s", p.max_reading_age}, {"force_band_N", p.force_band},
          {"max_out_of_band_time_s", p.max_out_of_band_time}, {"retract_speed_m_per_s", p.retract_speed},
          {"retract_distance_m", p.retract_distance}};
}

nlohmann::json ToJson(const ContactOptions& c) {
  return {{"enabled", c.enabled}, {"tare_time_s", c.tare_time}, {"confirm_ticks", c.confirm_ticks},
          {"damping_ratio", c.damping_ratio}, {"prior_spread_m", c.prior_spread},
          {"tracking_budget_N", c.tracking_budget}, {"unresolved_slope", c.unresolved_slope}};
}

nlohmann::json ToJson(const ControllerOptions& o) {
  return {{"kind", std::string(ControllerName(o.kind))}, {"period_s", o.period}, {"gains", ToJson(o.gains)},
          {"force_axes", o.force_axes}, {"plant", ToJson(o.plant)},
          {"enforce_stability_bound", o.enforce_stability_bound}, {"protection", ToJson(o.protection)},
          {"contact", ToJson(o.contact)}};
}

nlohmann::json ToJson(const EnvironmentOptions& e) {
  return {{"stiffness_N_per_m", e.stiffness}, {"friction", e.friction}, {"bonded", e.bonded},
          {"tool_radius_m", e.tool_radius}};
}

nlohmann::json ToJson(const RobotOptions& r) { return {{"lag_s", r.lag}, {"delay_cycles", r.delay_cycles}}; }

nlohmann::json ToJson(const SensorOptions& s) {
  return {{"noise_std_N", s.noise_std}, {"bias", Array(s.bias)}, {"seed", s.seed},
          {"nan_from_s", Optional(s.nan_from)}, {"stale_from_s", Optional(s.stale_from)},
          {"spike_probability", s.spike_probability}, {"spike_magnitude_N", s.spike_magnitude},
          {"dropout_probability", s.dropout_probability}};
}

nlohmann::json ToJson(const SimulationOptions& o) {
  return {{"environment", ToJson(o.environment)}, {"robot", ToJson(o.robot)}, {"sensor", ToJson(o.sensor)}};
}

}  // namespace glide::control
