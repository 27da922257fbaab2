#include "planning/plan_summary.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace glide {
namespace {

nlohmann::json Vec(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

const char* ViolationName(GateViolation v) {
  switch (v) {
    case GateViolation::kNone:
      return "none";
    case GateViolation::kSampleTooDeep:
      return "sample_too_deep";
    case GateViolation::kSegmentPassesThrough:
      return "segment_passes_through";
  }
  return "unknown";
}

}  // namespace

nlohmann::json ToJson(const LmdsOptions& o) {
  return {{"kappa_m_per_s", o.kappa},
          {"v_per_m", o.v},
          {"taper_radius_m", o.taper_radius},
          {"tool_radius_m", o.tool_radius},
          {"contact_gain_per_s", o.contact_gain},
          {"contact_band_m", o.contact_band},
          {"singular_radius_m", o.singular_radius},
          {"max_target_offset_m", o.max_target_offset},
          {"projection_iterations", o.projection_iterations},
          {"projection_tolerance_m", o.projection_tolerance},
          {"landing_speed_m_per_s", o.landing_speed},
          {"landing_band_m", o.landing_band},
          {"landing_rate_per_s", o.landing_rate},
          {"feed_m_per_s", o.feed}};
}

nlohmann::json ToJson(const IntegrationOptions& o) {
  return {{"time_step_s", o.time_step},
          {"max_steps", o.max_steps},
          {"convergence_tolerance_m", o.convergence_tolerance},
          {"max_start_penetration_m", o.max_start_penetration},
          {"contact_distance_m", o.contact_distance},
          {"integrator", o.integrator == Integrator::kRk4 ? "rk4" : "euler"}};
}

nlohmann::json ToJson(const GateOptions& o) {
  return {{"tolerance_m", o.tolerance},
          {"search_radius_m", o.search_radius},
          {"tool_radius_m", o.tool_radius},
          {"through_cosine", o.through_cosine}};
}

nlohmann::json ToJson(const GateReport& r) {
  return {{"penetration_free", r.penetration_free},
          {"violation", ViolationName(r.violation)},
          {"min_clearance_m", r.min_clearance_m},
          {"min_clearance_sample", r.min_clearance_sample},
          {"worst_depth_m", r.worst_depth_m},
          {"worst_sample", r.worst_sample},
          {"worst_point_m", Vec(r.worst_point)},
          {"tolerance_m", r.tolerance_m},
          {"samples", r.samples},
          {"closest_queries", r.closest_queries},
          {"rays", r.rays},
          {"verdict", r.Describe()}};
}

nlohmann::json PlanSummaryJson(const PlannedTrajectory& t, double tool_radius, const GateReport* gate) {
  double min_offset = std::numeric_limits<double>::infinity();
  double max_contact = 0.0;
  for (std::size_t i = 0; i < t.samples.size(); ++i) {
    const double offset = t.samples[i].gamma - tool_radius;
    min_offset = std::min(min_offset, offset);
    if (t.first_contact >= 0 && static_cast<int>(i) >= t.first_contact) max_contact = std::max(max_contact, std::abs(offset));
  }
  nlohmann::json j = {
      {"reached", t.reached},
      {"tool_radius_m", tool_radius},
      {"stop_reason", StopReasonName(t.stop)},
      {"final_error_m", t.final_error_m},
      {"steps", t.steps},
      {"duration_s", t.duration_s},
      {"path_length_m", t.path_length_m},
      {"target_m", Vec(t.target)},
      {"start_m", t.samples.empty() ? nlohmann::json(nullptr) : Vec(t.samples.front().x)},
      {"contact_time_s", t.first_contact >= 0 ? nlohmann::json(t.samples[static_cast<std::size_t>(t.first_contact)].t)
                                              : nlohmann::json(nullptr)},
      {"min_field_clearance_m", t.samples.empty() ? nlohmann::json(nullptr) : nlohmann::json(min_offset)},
      {"max_contact_offset_m", t.first_contact >= 0 ? nlohmann::json(max_contact) : nlohmann::json(nullptr)},
  };
  if (gate != nullptr) {
    j["min_clearance_m"] = gate->min_clearance_m;
    j["penetration_free"] = gate->penetration_free;
    j["gate"] = ToJson(*gate);
  } else {
    j["min_clearance_m"] = nullptr;
    j["penetration_free"] = nullptr;
    j["gate"] = nullptr;
  }
  return j;
}

}  // namespace glide
