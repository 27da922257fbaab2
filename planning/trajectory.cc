#include "planning/trajectory.h"

#include <cmath>

#include <fmt/format.h>

#include "io/error.h"

namespace glide {

const char* StopReasonName(StopReason reason) {
  switch (reason) {
    case StopReason::kConverged:
      return "converged";
    case StopReason::kStepLimit:
      return "step_limit";
    case StopReason::kLeftTrustedRegion:
      return "left_trusted_region";
  }
  return "unknown";
}

void ValidateIntegrationOptions(const IntegrationOptions& options) {
  const auto positive = [](double value, const char* name, const char* unit) {
    if (!std::isfinite(value) || value <= 0.0) {
      throw InputError(
          fmt::format("IntegrationOptions.{} must be a positive finite number [{}], got {}", name, unit, value));
    }
  };
  positive(options.time_step, "time_step", "s");
  positive(options.convergence_tolerance, "convergence_tolerance", "m");
  positive(options.contact_distance, "contact_distance", "m");
  if (!std::isfinite(options.max_start_penetration) || options.max_start_penetration < 0.0) {
    throw InputError(fmt::format("IntegrationOptions.max_start_penetration must be a finite number >= 0 [m], got {}",
                                 options.max_start_penetration));
  }
  if (options.max_steps < 1) {
    throw InputError(fmt::format("IntegrationOptions.max_steps must be at least 1, got {}", options.max_steps));
  }
  if (options.integrator != Integrator::kEuler && options.integrator != Integrator::kRk4) {
    throw InputError("IntegrationOptions.integrator is not a known integrator");
  }
}

}  // namespace glide
