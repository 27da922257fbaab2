#pragma once
// The metrics of one planned trajectory as JSON (the `TRAJ.json` beside `glide plan`'s
// CSV, and the plan stage of the pipeline's reports). Keys carry their units (_m, _s).

#include <nlohmann/json.hpp>

#include "planning/lmds.h"
#include "planning/penetration_gate.h"
#include "planning/trajectory.h"

namespace glide {

/// The options, for provenance.
nlohmann::json ToJson(const LmdsOptions& options);
nlohmann::json ToJson(const IntegrationOptions& options);
nlohmann::json ToJson(const GateOptions& options);
nlohmann::json ToJson(const GateReport& report);

/// Trajectory metrics: `reached`, `stop_reason`, `final_error_m`, `steps`, `duration_s`,
/// `path_length_m`, `target_m` (projected x*), `start_m`, `contact_time_s` (null if never),
/// `min_field_clearance_m` (min Gamma - tool_radius), `max_contact_offset_m` (max
/// |Gamma - tool_radius| after first contact), and from the gate (null without one)
/// `min_clearance_m`, `penetration_free`, and `gate` (the whole report).
nlohmann::json PlanSummaryJson(const PlannedTrajectory& trajectory, double tool_radius, const GateReport* gate);

}  // namespace glide
