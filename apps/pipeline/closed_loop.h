#pragma once
// The closed plan-control loop of the paper's experiment: every control tick the LMDS is
// re-evaluated where the simulated tool really is, its velocity advances the reference
// X_d, and the force controller presses along -n around X_d (control does not depend on
// planning; this library joins them).
//
// What "where the tool really is" means here: the tool sits a few millimetres inside the
// reference (the admittance offset that makes the press), so evaluating the LMDS at the
// raw tool position would make its contact term pull X_d back out, against the force
// loop. The planner is evaluated at the tool's position moved along the normal back to
// the reference's level: x_eval = X_d + (I - n n^T)(x_tool - X_d). Tangentially that is
// the real tool (friction, lag and delay show up in the path), normally it is the plan.
//
// The contact transition is the one `glide control`'s replay has (docs/method.md,
// "Contact transition"): the planner lands the reference slowly within the field's error
// band (LmdsOptions::landing_speed), the controller counts the reference's descent against
// its approach speed, and from first contact on it holds the reference at its height of
// that moment: the reference's height Gamma - r_tool goes to the controller every tick.
// After the contact rise the planner's clock (the LMDS step, a program's attractor) runs at
// the controller's FeedScale: the feed the force loop can follow.

#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "control/contact_simulation.h"
#include "planning/coverage.h"
#include "planning/lmds.h"
#include "planning/program.h"
#include "surface/distance_field.h"

namespace glide {

struct ClosedLoopOptions {
  double desired_force = 10.0;      // F_d, compressive [N] (the paper's -10 N sensor reading)
  double max_duration = 30.0;       // [s] the approach stops here even if the target is not reached (on the
                                    //     planner's clock, which the controller's FeedScale slows)
  double arrival_tolerance = 1e-3;  // [m] |X_d - x*| at which the target counts as reached
  double hold_time = control::kDefaultHoldS;  // [s] kept pressing at the arrival reference (HoldAtEnd), >= 0

  /// `desired_force_N`, `max_duration_s`, `arrival_tolerance_m`, `hold_s`.
  [[nodiscard]] nlohmann::json ToJson() const;
};

struct ClosedLoopResult {
  std::vector<control::SimulationTick> ticks;  // one per control period
  std::vector<Eigen::Vector3d> references;     // X_d per tick [m]
  std::vector<TrajectoryPhase> phases;         // per tick: approach, then (a region's program) contact and turn
  bool reached = false;                        // X_d came within arrival_tolerance of x*
  bool retracted = false;                      // the controller retracted (a fault) at some tick
  double final_error_m = 0.0;                  // |x_tool - x*| at the last tick, tangentially [m]
  int stopped_at_tick = -1;                    // tick of the first retract, or -1
};

/// `lmds` with the landing of the contact transition: speed the controller's ApproachSpeed
/// at `desired_force`, band LandingBand(heldout_rms_m) (the fit's held-out residual RMS).
/// The planner of `glide run` and of `glide plan` lands this way.
LmdsOptions WithLanding(LmdsOptions lmds, const control::ControllerOptions& controller, double desired_force,
                        double heldout_rms_m);

/// Runs the loop from `start` (the tool is put there at rest) toward `target` on `field`
/// with the planner's options `lmds`. The
/// approach ends on arrival, at max_duration, on a retract (which then plays out for
/// retract_distance), or when the planner reports the field untrusted. On arrival the
/// loop keeps pressing at its last reference for hold_time (control::HoldAtEnd, the hold
/// `glide control` replays end with too) and then stops; a retract during the hold is
/// recorded and plays out.
/// @throws InputError on bad options or a target the planner refuses.
ClosedLoopResult RunClosedLoop(const DistanceField& field, const Eigen::Vector3d& target, const LmdsOptions& lmds,
                               control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                               const ClosedLoopOptions& options = {});

/// The same loop along a region's program (planning/program.h): the attractor moves along
/// `path` at the program's feed, advanced each tick from where the planner is evaluated (the
/// real tool at the reference's level), and the LMDS (`lmds`, with ProgramLmdsOptions'
/// tangential cap) tracks it; arrival is the attractor at the path's end and the reference
/// within arrival_tolerance of it, then the hold. max_duration is extended by three times the
/// path's duration at the feed. The lift at the end is not simulated (the force is 0 there).
/// @throws InputError on bad options.
ClosedLoopResult RunClosedLoop(const DistanceField& field, const CoveragePath& path, const LmdsOptions& lmds,
                               control::ContactSimulation& simulation, const Eigen::Vector3d& start,
                               const ProgramOptions& program, const ClosedLoopOptions& options = {});

}  // namespace glide
