#pragma once
// A region's polishing program: the LMDS (planning/lmds.h) tracking an attractor that moves
// along a coverage path (planning/coverage.h) at the feed speed (docs/method.md, "Region
// polishing").
//
// The attractor waits at the path's first point until the tool is within `lead` of it and
// within start_height of the level set (the approach: the LMDS lands the tool and slides it
// there, as for a single stroke); from then on
// it advances along the path at the feed, s <- min(L, s + v_feed dt), but only while the tool
// is within `lead` of it, so it never runs away from a tool held back (by a turn, friction,
// the force loop). The LMDS's own feed cap is set above v_feed (feed_headroom) so the tool can
// close the lag the taper leaves (about v_feed taper_radius / kappa, 1 mm at the defaults).
// The program ends when the attractor is at the path's end and the tool within the
// convergence tolerance of it; the plan then lifts the tool off along the normal.

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "io/geometry.h"
#include "planning/coverage.h"
#include "planning/lmds.h"
#include "planning/trajectory.h"

namespace glide {

struct ProgramOptions {
  double feed = 0.02;            // [m/s] v_feed: the attractor's speed along the path
  double lead = 0.003;           // [m]   the attractor waits when the tool is farther than this behind
  double start_height = 2e-4;    // [m]   it starts once the tool is also within this of the level set (landed)
  double feed_headroom = 1.5;    //       the LMDS's tangential cap is feed_headroom * v_feed
  double retract_height = 0.01;  // [m]   the plan lifts the tool this far along the normal at the end (0: no lift)
  double retract_speed = 0.01;   // [m/s]

  /// @throws InputError naming the bad field.
  void Validate() const;
  /// Every field, SI units in the key names.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// The moving attractor (see the file comment). Allocation-free after construction.
class PathAttractor {
 public:
  /// `path` must outlive the attractor. @throws InputError on an empty path or bad options.
  PathAttractor(const CoveragePath& path, const ProgramOptions& options);

  /// The tool is at x, `height` = Gamma(x) - tool_radius above the level set, after a step of
  /// dt [s]: advances the attractor and returns it.
  const Eigen::Vector3d& Advance(const Eigen::Vector3d& x, double height, double dt) noexcept;

  /// kApproach until the tool first reached the path, then the phase of the path at the attractor.
  [[nodiscard]] TrajectoryPhase phase() const noexcept;
  /// The attractor is at the path's end.
  [[nodiscard]] bool at_end() const noexcept { return s_ >= path_->length(); }
  [[nodiscard]] const Eigen::Vector3d& target() const noexcept { return target_; }
  [[nodiscard]] double arc_length() const noexcept { return s_; }

 private:
  const CoveragePath* path_;
  ProgramOptions options_;
  bool started_ = false;
  double s_ = 0.0;
  std::size_t segment_ = 0;  // path_->arc_length[segment_] <= s_ < arc_length[segment_ + 1]
  Eigen::Vector3d target_;
};

/// The LMDS options of a program: `lmds` with its tangential cap raised to
/// feed_headroom * feed (the cap must exceed the attractor's feed for the tool to keep up).
LmdsOptions ProgramLmdsOptions(LmdsOptions lmds, const ProgramOptions& program);

/// Integrates the program from x0: `lmds` (whose target is moved along `path`, so it is
/// changed) from x0 onto the path's first point, along the whole path, then the lift. The
/// samples' phases are the attractor's (approach, contact, turn) and retract for the lift.
/// The step limit is the integration options' plus three times the path's duration at the
/// feed. @throws as IntegrateTrajectory does for x0, and InputError on bad options.
template <DistanceFieldLike Field>
PlannedTrajectory IntegrateProgram(Lmds<Field>& lmds, const Eigen::Vector3d& x0, const CoveragePath& path,
                                   const ProgramOptions& program, const IntegrationOptions& options = {}) {
  ValidateIntegrationOptions(options);
  program.Validate();
  PathAttractor attractor(path, program);
  lmds.MoveTarget(path.points.front());
  LmdsState state = internal::CheckStart(lmds, x0, options);
  const double h = options.time_step;
  const long long limit =
      options.max_steps + static_cast<long long>(std::ceil(3.0 * path.length() / (program.feed * h)));

  PlannedTrajectory out;
  out.target = path.points.back();
  out.samples.reserve(static_cast<std::size_t>(std::min<long long>(limit, 2000000)) + 1);
  Eigen::Vector3d heading = path.points.front() - x0;
  const double r_tool = lmds.options().tool_radius;
  const auto record = [&](double t, const Eigen::Vector3d& x, const FieldSample& field, const Eigen::Vector3d& v,
                          TrajectoryPhase phase) {
    internal::AppendSample(out, t, x, field, v, heading, r_tool, options.contact_distance).phase = phase;
  };
  Eigen::Vector3d x = x0;
  record(0.0, x, state.field, state.velocity, TrajectoryPhase::kApproach);
  out.stop = StopReason::kStepLimit;
  long long step = 0;
  for (;; ++step) {
    lmds.MoveTarget(attractor.Advance(x, state.field.gamma - r_tool, h));
    if (attractor.at_end() && (x - out.target).norm() <= options.convergence_tolerance) {
      out.stop = StopReason::kConverged;
      break;
    }
    if (step >= limit) break;
    state = lmds.Evaluate(x, state.field);  // the attractor moved; the field at x did not
    LmdsState next_state;
    if (!internal::StepOrStop(lmds, x, state, h, options.integrator, out, next_state)) break;
    state = next_state;
    record(static_cast<double>(step + 1) * h, x, next_state.field, next_state.velocity, attractor.phase());
  }
  out.reached = out.stop == StopReason::kConverged;
  out.final_error_m = (out.samples.back().x - out.target).norm();
  if (out.reached && program.retract_height > 0.0) {
    // The lift: straight out along the last normal; Gamma read off the field for the gate.
    const Eigen::Vector3d n = out.samples.back().n;
    const Eigen::Vector3d v = program.retract_speed * n;
    const auto lift_steps = static_cast<long long>(std::ceil(program.retract_height / (program.retract_speed * h)));
    const double t0 = out.samples.back().t;
    const Eigen::Vector3d from = x;
    for (long long k = 1; k <= lift_steps; ++k) {
      const double rise = std::min(program.retract_height, static_cast<double>(k) * program.retract_speed * h);
      const Eigen::Vector3d y = from + rise * n;
      FieldSample at = lmds.field().Evaluate(y);
      at.normal = n;
      record(t0 + static_cast<double>(k) * h, y, at, v, TrajectoryPhase::kRetract);
    }
  }
  out.steps = static_cast<int>(out.samples.size()) - 1;
  out.duration_s = out.samples.back().t;
  return out;
}

}  // namespace glide
