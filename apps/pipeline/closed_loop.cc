#include "apps/pipeline/closed_loop.h"

#include <cmath>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {

ClosedLoopResult RunClosedLoop(const DistanceField& field, const Eigen::Vector3d& target, const LmdsOptions& planner,
                               control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                               const ClosedLoopOptions& options) {
  if (!(options.desired_force > 0.0) || !std::isfinite(options.desired_force)) {
    throw InputError(fmt::format("closed loop: desired force {} N must be positive", options.desired_force));
  }
  if (!(options.max_duration > 0.0) || !(options.hold_time >= 0.0) || !(options.arrival_tolerance > 0.0)) {
    throw InputError("closed loop: max_duration and arrival_tolerance must be positive, hold_time non-negative");
  }
  if (!start.allFinite()) throw InputError("closed loop: start has a non-finite coordinate");
  if (!(options.standoff >= 0.0) || !std::isfinite(options.standoff)) {
    throw InputError(fmt::format("closed loop: standoff {} m must be non-negative", options.standoff));
  }
  LmdsOptions lifted = planner;
  lifted.tool_radius += options.standoff;
  lifted.max_target_offset += options.standoff;
  const Lmds<DistanceField> lmds(field, target, lifted);

  const double period = simulation.period();
  const auto max_ticks = static_cast<std::size_t>(std::ceil(options.max_duration / period));
  ClosedLoopResult result;
  result.ticks.reserve(max_ticks);
  result.references.reserve(max_ticks);

  simulation.Reset(start);
  Eigen::Vector3d reference = start;
  Eigen::Vector3d tool = start;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double arrived_at = -1.0;
  double retract_until = -1.0;

  for (std::size_t tick = 0; tick < max_ticks; ++tick) {
    // Planner at the real tool, moved back to the reference's level along the normal.
    const Eigen::Vector3d offset = tool - reference;
    const Eigen::Vector3d at = reference + offset - normal * normal.dot(offset);
    const LmdsState plan = lmds.Evaluate(at);
    if (plan.status != LmdsStatus::kOk) break;  // untrusted field: hold nothing, stop here
    normal = plan.field.normal;
    reference = at + period * plan.velocity;

    control::ToolReference ask;
    ask.position = reference;
    ask.normal = normal;
    ask.desired_force = options.desired_force;
    const control::SimulationTick state = simulation.Step(ask);
    result.ticks.push_back(state);
    result.references.push_back(reference);
    tool = state.position;

    if (control::IsRetract(state.status) && !result.retracted) {
      result.retracted = true;
      result.stopped_at_tick = static_cast<int>(tick);
      const auto& protection = simulation.controller().options().protection;
      retract_until = state.t + protection.retract_distance / protection.retract_speed;
    }
    if (result.retracted) {
      if (state.t >= retract_until) break;
      continue;
    }
    if (arrived_at < 0.0 && (reference - lmds.target()).norm() <= options.arrival_tolerance) {
      arrived_at = state.t;
      result.reached = true;
    }
    if (arrived_at >= 0.0 && state.t - arrived_at >= options.hold_time) break;
  }
  if (!result.ticks.empty()) {
    const Eigen::Vector3d error = result.ticks.back().position - lmds.target();
    result.final_error_m = (error - normal * normal.dot(error)).norm();
  }
  return result;
}

}  // namespace glide
