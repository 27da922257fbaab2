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

/// Checks IntegrationOptions. @throws InputError naming the first bad field.
void ValidateIntegrationOptions(const IntegrationOptions& options);

/// Integrates x' = g(x) from x0 with a fixed step until convergence, the step limit, or
/// the field stops being usable (unknown space or a weak gradient; refused_step says where).
/// Each sample records t, x, g(x), n(x), Gamma(x).
/// @throws SafetyError if x0 lies in unknown space (FieldSpace::kUnknown); InputError if x0
/// is non-finite, where the field's gradient is too weak, or more than
/// max_start_penetration below the level set.
template <DistanceFieldLike Field>
PlannedTrajectory IntegrateTrajectory(const Lmds<Field>& lmds, const Eigen::Vector3d& x0,
                                      const IntegrationOptions& options = {}) {
  ValidateIntegrationOptions(options);
  if (!x0.allFinite()) throw InputError("start has a non-finite coordinate");
  const LmdsState start = lmds.Evaluate(x0);
  if (start.field.status == FieldStatus::kOutsideTrustedRegion) internal::RefuseUnknownSpace("start", x0);
  if (start.status != LmdsStatus::kOk) {
    throw InputError(fmt::format("start {}: the field has no reliable normal there (gradient too weak)",
                                 internal::FormatPoint(x0)));
  }
  const double r_tool = lmds.options().tool_radius;
  const double start_offset = start.field.gamma - r_tool;
  if (start_offset < -options.max_start_penetration) {
    throw InputError(fmt::format("start {} is below the surface (Gamma - tool_radius = {:.4f} m, allowed down to "
                                 "-{:.4f} m): start above the workpiece",
                                 internal::FormatPoint(x0), start_offset, options.max_start_penetration));
  }

  PlannedTrajectory out;
  out.target = lmds.target();
  const double h = options.time_step;
  const auto record = [&](double t, const Eigen::Vector3d& x, const LmdsState& s) {
    TrajectorySample sample;
    sample.t = t;
    sample.x = x;
    sample.v = s.velocity;
    sample.n = s.field.normal;
    sample.gamma = s.field.gamma;
    if (out.first_contact < 0 && std::abs(s.field.gamma - r_tool) <= options.contact_distance) {
      out.first_contact = static_cast<int>(out.samples.size());
    }
    out.samples.push_back(sample);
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
    Eigen::Vector3d next;
    bool trusted = true;
    if (options.integrator == Integrator::kEuler) {
      next = x + h * state.velocity;
    } else {
      Eigen::Vector3d k2 = Eigen::Vector3d::Zero(), k3 = Eigen::Vector3d::Zero(), k4 = Eigen::Vector3d::Zero();
      const Eigen::Vector3d& k1 = state.velocity;
      trusted = lmds.Velocity(x + 0.5 * h * k1, k2) && lmds.Velocity(x + 0.5 * h * k2, k3) &&
                lmds.Velocity(x + h * k3, k4);
      next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    const LmdsState next_state = trusted ? lmds.Evaluate(next) : LmdsState{};
    if (!trusted || next_state.status != LmdsStatus::kOk) {
      out.stop = StopReason::kLeftTrustedRegion;
      out.refused_step = x + h * state.velocity;
      break;
    }
    out.path_length_m += (next - x).norm();
    x = next;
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
