#include "apps/pipeline/closed_loop.h"

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {

LmdsOptions WithLanding(LmdsOptions lmds, const control::ControllerOptions& controller, double desired_force,
                        double heldout_rms_m) {
  lmds.landing_band = LandingBand(heldout_rms_m);
  lmds.landing_speed = control::ApproachSpeed(controller, desired_force);
  return lmds;
}

namespace {

// The loop of both RunClosedLoop overloads; `attractor` null: a fixed target.
ClosedLoopResult Loop(Lmds<DistanceField>& lmds, PathAttractor* attractor, double extra_duration,
                      control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                      const ClosedLoopOptions& options) {
  if (!(options.desired_force > 0.0) || !std::isfinite(options.desired_force)) {
    throw InputError(fmt::format("closed loop: desired force {} N must be positive", options.desired_force));
  }
  if (!(options.max_duration > 0.0) || !(options.arrival_tolerance > 0.0)) {
    throw InputError("closed loop: max_duration and arrival_tolerance must be positive");
  }
  control::ValidateHold(options.hold_time, "closed loop: hold_time");
  if (!start.allFinite()) throw InputError("closed loop: start has a non-finite coordinate");
  const LmdsOptions& planner = lmds.options();

  const double period = simulation.period();
  // max_duration is on the planner's clock, which the feed scale slows (at most to
  // kMinFeedScale of the wall clock).
  const auto max_ticks =
      static_cast<std::size_t>(std::ceil((options.max_duration + extra_duration) / (period * control::kMinFeedScale)));
  double planned_time = 0.0;
  ClosedLoopResult result;

  simulation.Reset(start);
  Eigen::Vector3d reference = start;
  Eigen::Vector3d tool = start;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double height = std::numeric_limits<double>::quiet_NaN();
  double retract_until = -1.0;
  // A retract (latched in the controller) marks the result and plays out for the retract
  // distance; true once it has.
  auto retract_played_out = [&](const control::SimulationTick& state, std::size_t tick) {
    if (control::IsRetract(state.status) && !result.retracted) {
      result.retracted = true;
      result.stopped_at_tick = static_cast<int>(tick);
      const auto& protection = simulation.controller().options().protection;
      retract_until = state.t + protection.retract_distance / protection.retract_speed;
    }
    return result.retracted && state.t >= retract_until;
  };

  for (std::size_t tick = 0; tick < max_ticks; ++tick) {
    // Planner at the real tool, moved back to the reference's level along the normal.
    const Eigen::Vector3d offset = tool - reference;
    const Eigen::Vector3d at = reference + offset - normal * normal.dot(offset);
    const FieldSample here = lmds.field().Evaluate(at);
    // The planner's clock runs at the rate the force loop can follow (FeedScale).
    const double step = period * simulation.controller().FeedScale();
    planned_time += step;
    if (planned_time > options.max_duration + extra_duration) break;
    if (attractor != nullptr) lmds.MoveTarget(attractor->Advance(at, here.gamma - planner.tool_radius, step));
    const LmdsState plan = lmds.Evaluate(at, here);
    if (plan.status != LmdsStatus::kOk) break;  // untrusted field: hold nothing, stop here
    normal = plan.field.normal;
    // The velocity found where the tool is advances the reference (the tool follows the
    // reference a tick late: restarting the reference from the tool would halve the speed).
    reference = reference + step * plan.velocity;
    // Gamma at the new reference, to first order in the step.
    height = plan.field.gamma + step * plan.field.gradient.dot(plan.velocity) - planner.tool_radius;

    control::ToolReference ask;
    ask.position = reference;
    ask.normal = normal;
    ask.desired_force = options.desired_force;
    ask.height = height;
    const control::SimulationTick state = simulation.Step(ask);
    result.ticks.push_back(state);
    result.references.push_back(reference);
    result.phases.push_back(attractor != nullptr ? attractor->phase() : TrajectoryPhase::kApproach);
    tool = state.position;

    if (retract_played_out(state, tick)) break;
    if (result.retracted) continue;
    if ((attractor == nullptr || attractor->at_end()) && (reference - lmds.target()).norm() <= options.arrival_tolerance) {
      result.reached = true;
      break;
    }
  }

  // The hold: keep pressing at the trajectory's last point (the reference on arrival) for
  // hold_time, the same mechanism as `glide control`'s replay. It runs its whole length; a
  // retract during it is recorded, and if it has not played out by the hold's end the
  // tool stays there until it has.
  if (result.reached) {
    control::ToolReference last;
    last.position = reference;
    last.normal = normal;
    last.desired_force = options.desired_force;
    last.height = height;
    const std::size_t from = result.ticks.size();
    control::HoldAtEnd(simulation, last, options.hold_time, result.ticks);
    bool played_out = false;
    for (std::size_t i = from; i < result.ticks.size(); ++i) played_out = retract_played_out(result.ticks[i], i);
    if (result.retracted && !played_out) {
      control::HoldAtEnd(simulation, last, retract_until - result.ticks.back().t, result.ticks);
    }
    result.references.resize(result.ticks.size(), reference);
    result.phases.resize(result.ticks.size(), result.phases.empty() ? TrajectoryPhase::kApproach : result.phases.back());
  }
  if (!result.ticks.empty()) {
    const Eigen::Vector3d error = result.ticks.back().position - lmds.target();
    result.final_error_m = (error - normal * normal.dot(error)).norm();
  }
  return result;
}

}  // namespace

ClosedLoopResult RunClosedLoop(const DistanceField& field, const Eigen::Vector3d& target, const LmdsOptions& planner,
                               control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                               const ClosedLoopOptions& options) {
  Lmds<DistanceField> lmds(field, target, planner);
  return Loop(lmds, nullptr, 0.0, simulation, start, options);
}

ClosedLoopResult RunClosedLoop(const DistanceField& field, const CoveragePath& path, const LmdsOptions& planner,
                               control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                               const ProgramOptions& program, const ClosedLoopOptions& options) {
  PathAttractor attractor(path, program);
  Lmds<DistanceField> lmds(field, path.points.front(), planner);
  return Loop(lmds, &attractor, 3.0 * path.length() / program.feed, simulation, start, options);
}

nlohmann::json ClosedLoopOptions::ToJson() const {
  return {{"desired_force_N", desired_force},
          {"max_duration_s", max_duration},
          {"arrival_tolerance_m", arrival_tolerance},
          {"hold_s", hold_time}};
}

}  // namespace glide
