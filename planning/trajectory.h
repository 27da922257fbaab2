#pragma once
// Integrating the LMDS (planning/lmds.h) from a start x0 to its target x* with a fixed
// step, into the trajectory samples of io/geometry.h (t, x, v, n, Gamma).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <fmt/format.h>

#include "io/error.h"
#include "io/geometry.h"
#include "planning/lmds.h"

namespace glide {

enum class Integrator : std::uint8_t {
  kEuler = 0,  // first order, for comparison only
  kRk4 = 1,    // classical fourth-order Runge-Kutta (the default)
};

struct IntegrationOptions {
  double time_step = 1e-3;               // [s]  fixed step
  int max_steps = 30000;                 //      step limit (30 s at the default step)
  double convergence_tolerance = 1e-4;   // [m]  stop when |x - x*| is at most this
  double max_start_penetration = 5e-4;   // [m]  a start deeper below Gamma = tool_radius is refused
  double contact_distance = 1e-3;        // [m]  |Gamma - tool_radius| that counts as "in contact"
  Integrator integrator = Integrator::kRk4;
};

enum class StopReason : std::uint8_t {
  kConverged = 0,          // |x - x*| <= convergence_tolerance
  kStepLimit = 1,          // max_steps taken without converging
  kLeftTrustedRegion = 2,  // the next step would evaluate the field where it is untrusted
};

/// "converged", "step_limit", "left_trusted_region".
const char* StopReasonName(StopReason reason);

struct PlannedTrajectory {
  std::vector<TrajectorySample> samples;      // samples[0] is the start; one per step after it
  StopReason stop = StopReason::kStepLimit;
  bool reached = false;                       // stop == kConverged
  Eigen::Vector3d target = Eigen::Vector3d::Zero();  // the projected x* [m]
  double final_error_m = 0.0;                 // |x_last - x*| [m]
  int steps = 0;                              // integration steps taken (samples.size() - 1)
  double duration_s = 0.0;                    // [s]
  double path_length_m = 0.0;                 // sum of |x_{k+1} - x_k| [m]
  int first_contact = -1;                     // first sample with |Gamma - tool_radius| <= contact_distance, or -1
  // stop == kLeftTrustedRegion: the last sample's next step x + h g(x), where the field was
  // untrusted (FieldSpace::kUnknown or a weak gradient) [m]
  Eigen::Vector3d refused_step = Eigen::Vector3d::Constant(std::nan(""));
};

/// Sets `sample`'s orientation q from its normal and velocity (DesiredToolRotation: tool z
/// along -n, tool x along the tangential heading). `heading` carries the last heading from
/// sample to sample: where the tangential speed is below 0.1 mm/s (at rest, or moving along
/// the normal) the previous heading is kept, so the orientation does not spin about n.
inline void SetToolOrientation(TrajectorySample& sample, Eigen::Vector3d& heading) noexcept {
  const Eigen::Vector3d tangential = sample.v - sample.n * sample.n.dot(sample.v);
  if (tangential.norm() > 1e-4) heading = tangential;
  sample.q = Eigen::Quaterniond(DesiredToolRotation(sample.n, heading));
  sample.q.normalize();
}

/// Checks IntegrationOptions. @throws InputError naming the first bad field.
void ValidateIntegrationOptions(const IntegrationOptions& options);

namespace internal {

/// One fixed step of x' = g(x) from x (where g's evaluation is `state`) to `next` and its
/// evaluation `next_state`; false if any evaluation met untrusted field.
template <DistanceFieldLike Field>
bool IntegrationStep(const Lmds<Field>& lmds, const Eigen::Vector3d& x, const LmdsState& state, double h,
                     Integrator integrator, Eigen::Vector3d& next, LmdsState& next_state) noexcept {
  bool trusted = true;
  if (integrator == Integrator::kEuler) {
    next = x + h * state.velocity;
  } else {
    Eigen::Vector3d k2 = Eigen::Vector3d::Zero(), k3 = Eigen::Vector3d::Zero(), k4 = Eigen::Vector3d::Zero();
    const Eigen::Vector3d& k1 = state.velocity;
    trusted = lmds.Velocity(x + 0.5 * h * k1, k2) && lmds.Velocity(x + 0.5 * h * k2, k3) &&
              lmds.Velocity(x + h * k3, k4);
    next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  if (!trusted) return false;
  next_state = lmds.Evaluate(next);
  return next_state.status == LmdsStatus::kOk;
}

/// One step from x (g's evaluation there `state`) into `out`: on success x becomes the next
/// point, `next_state` its evaluation, and the step's length is added to the path; where any
/// evaluation meets untrusted field, out.stop and out.refused_step say so and it returns false.
template <DistanceFieldLike Field>
bool StepOrStop(const Lmds<Field>& lmds, Eigen::Vector3d& x, const LmdsState& state, double h, Integrator integrator,
                PlannedTrajectory& out, LmdsState& next_state) noexcept {
  Eigen::Vector3d next;
  if (state.status != LmdsStatus::kOk || !IntegrationStep(lmds, x, state, h, integrator, next, next_state)) {
    out.stop = StopReason::kLeftTrustedRegion;
    out.refused_step = x + h * state.velocity;
    return false;
  }
  out.path_length_m += (next - x).norm();
  x = next;
  return true;
}

/// Appends the sample (t, x, v, the field's normal and Gamma, the tool orientation carried by
/// `heading`) to `out`, marking out.first_contact at the first one within contact_distance of
/// the level set Gamma = tool_radius; returns it for the caller to set its phase.
inline TrajectorySample& AppendSample(PlannedTrajectory& out, double t, const Eigen::Vector3d& x,
                                      const FieldSample& field, const Eigen::Vector3d& v, Eigen::Vector3d& heading,
                                      double tool_radius, double contact_distance) {
  TrajectorySample sample;
  sample.t = t;
  sample.x = x;
  sample.v = v;
  sample.n = field.normal;
  sample.gamma = field.gamma;
  SetToolOrientation(sample, heading);
  if (out.first_contact < 0 && std::abs(field.gamma - tool_radius) <= contact_distance) {
    out.first_contact = static_cast<int>(out.samples.size());
  }
  out.samples.push_back(sample);
  return out.samples.back();
}

/// The checks of a start x0 for `lmds`. @throws as IntegrateTrajectory documents.
template <DistanceFieldLike Field>
LmdsState CheckStart(const Lmds<Field>& lmds, const Eigen::Vector3d& x0, const IntegrationOptions& options) {
  if (!x0.allFinite()) throw InputError("start has a non-finite coordinate");
  const LmdsState start = lmds.Evaluate(x0);
  if (start.field.status == FieldStatus::kOutsideTrustedRegion) RefuseUnknownSpace("start", x0);
  if (start.status != LmdsStatus::kOk) {
    throw InputError(fmt::format("start {}: the field has no reliable normal there (gradient too weak)",
                                 FormatPoint(x0)));
  }
  const double start_offset = start.field.gamma - lmds.options().tool_radius;
  if (start_offset < -options.max_start_penetration) {
    throw InputError(fmt::format("start {} is below the surface (Gamma - tool_radius = {:.4f} m, allowed down to "
                                 "-{:.4f} m): start above the workpiece",
                                 FormatPoint(x0), start_offset, options.max_start_penetration));
  }
  return start;
}

}  // namespace internal

/// Integrates x' = g(x) from x0 with a fixed step until convergence, the step limit, or
/// the field stops being usable (unknown space or a weak gradient; refused_step says where).
/// Each sample records t, x, g(x), n(x), Gamma(x), the tool orientation (SetToolOrientation)
/// and its phase: approach up to the first sample in contact, contact from there on.
/// @throws SafetyError if x0 lies in unknown space (FieldSpace::kUnknown); InputError if x0
/// is non-finite, where the field's gradient is too weak, or more than
/// max_start_penetration below the level set.
template <DistanceFieldLike Field>
PlannedTrajectory IntegrateTrajectory(const Lmds<Field>& lmds, const Eigen::Vector3d& x0,
                                      const IntegrationOptions& options = {}) {
  ValidateIntegrationOptions(options);
  const LmdsState start = internal::CheckStart(lmds, x0, options);
  const double r_tool = lmds.options().tool_radius;

  PlannedTrajectory out;
  out.target = lmds.target();
  const double h = options.time_step;
  Eigen::Vector3d heading = lmds.target() - x0;
  const auto record = [&](double t, const Eigen::Vector3d& x, const LmdsState& s) {
    internal::AppendSample(out, t, x, s.field, s.velocity, heading, r_tool, options.contact_distance).phase =
        out.first_contact >= 0 ? TrajectoryPhase::kContact : TrajectoryPhase::kApproach;
  };
  out.samples.reserve(static_cast<std::size_t>(std::min(options.max_steps, 20000)) + 1);
  Eigen::Vector3d x = x0;
  LmdsState state = start;
  record(0.0, x, state);
  out.stop = StopReason::kStepLimit;
  for (int step = 0;; ++step) {
    if ((x - out.target).norm() <= options.convergence_tolerance) {
      out.stop = StopReason::kConverged;
      break;
    }
    if (step >= options.max_steps) break;
    LmdsState next_state;
    if (!internal::StepOrStop(lmds, x, state, h, options.integrator, out, next_state)) break;
    state = next_state;
    record(static_cast<double>(step + 1) * h, x, state);
  }
  out.reached = out.stop == StopReason::kConverged;
  out.steps = static_cast<int>(out.samples.size()) - 1;
  out.duration_s = out.samples.back().t;
  out.final_error_m = (out.samples.back().x - out.target).norm();
  return out;
}

}  // namespace glide
