#include "control/controller.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <fmt/format.h>

#include "control/stability.h"
#include "io/error.h"

namespace glide::control {

namespace {

constexpr std::array<const char*, 6> kAxisNames = {"x", "y", "z", "rx", "ry", "rz"};

void RequireFinite(double value, const std::string& what) {
  if (!std::isfinite(value)) throw InputError(fmt::format("controller: {} = {} is not a finite number", what, value));
}

void RequirePositive(double value, const std::string& what) {
  RequireFinite(value, what);
  if (value <= 0.0) throw InputError(fmt::format("controller: {} = {} must be > 0", what, value));
}

void RequireNonNegative(double value, const std::string& what) {
  RequireFinite(value, what);
  if (value < 0.0) throw InputError(fmt::format("controller: {} = {} must be >= 0", what, value));
}

}  // namespace

std::string_view ControllerName(ControllerKind kind) noexcept {
  switch (kind) {
    case ControllerKind::kIntegralAdaptiveAdmittance:
      return "iaac";
    case ControllerKind::kAdmittance:
      return "admittance";
    case ControllerKind::kPositionAdaptive:
      return "pos-adaptive";
    case ControllerKind::kVelocityAdaptive:
      return "vel-adaptive";
  }
  return "unknown";
}

ControllerKind ParseControllerKind(std::string_view name) {
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kAdmittance,
                              ControllerKind::kPositionAdaptive, ControllerKind::kVelocityAdaptive}) {
    if (name == ControllerName(kind)) return kind;
  }
  throw InputError(
      fmt::format("controller: unknown controller '{}' (expected iaac, admittance, pos-adaptive or vel-adaptive)", name));
}

std::string_view StatusName(ControlStatus status) noexcept {
  switch (status) {
    case ControlStatus::kFreeSpace:
      return "free";
    case ControlStatus::kInContact:
      return "contact";
    case ControlStatus::kSoftLimited:
      return "soft_limit";
    case ControlStatus::kVelocityLimited:
      return "velocity_limit";
    case ControlStatus::kRetractNaN:
      return "retract_nan";
    case ControlStatus::kRetractStale:
      return "retract_stale";
    case ControlStatus::kRetractHardLimit:
      return "retract_hard_limit";
    case ControlStatus::kRetractOutOfBand:
      return "retract_out_of_band";
  }
  return "unknown";
}

AdmittanceGains DefaultGains() { return AdmittanceGains{}; }

namespace internal {

AxisStep AdvanceAxis(ControllerKind kind, const AxisGains& gains, double period, double force_error, bool integrate,
                     double integral_limit, double velocity_min, double velocity_max, AxisLawState* state) noexcept {
  AxisLawState& s = *state;
  double drive = force_error;  // the right-hand side of M e'' = ... [N]
  switch (kind) {
    case ControllerKind::kIntegralAdaptiveAdmittance:
      // Eq. 20: the sum includes this tick's error.
      if (integrate) s.integral += force_error * period;
      break;
    case ControllerKind::kAdmittance:
      break;
    case ControllerKind::kPositionAdaptive:
    case ControllerKind::kVelocityAdaptive:
      // Eq. 14 / 16: Phi(t) = Phi(t - T) + sigma (F_d - F_e)(t - T) / k (or / b): the
      // compensation uses the errors up to the previous tick. With sigma = k_i T, k Phi (or
      // b Phi) = k_i * integral, so all four laws share one gain k_i [1/s].
      if (integrate) s.integral += s.previous_error * period;
      break;
  }
  s.previous_error = integrate ? force_error : 0.0;
  if (kind != ControllerKind::kAdmittance && gains.ki > 0.0) {
    const double bound = integral_limit / gains.ki;  // anti-windup: |k_i * integral| <= limit
    s.integral = std::clamp(s.integral, -bound, bound);
    drive += gains.ki * s.integral;
  }
  drive -= gains.b * s.velocity;
  // Eq. 15 has no stiffness term: velocity compensation acts on the damper alone.
  if (kind != ControllerKind::kVelocityAdaptive) drive -= gains.k * s.offset;
  const double wanted = s.velocity + drive / gains.m * period;  // Eq. 20-21 (semi-implicit Euler)
  const double velocity = std::clamp(wanted, velocity_min, velocity_max);
  AxisStep out;
  out.acceleration = (velocity - s.velocity) / period;
  out.velocity_clipped = velocity != wanted;
  s.velocity = velocity;
  s.offset += velocity * period;
  return out;
}

}  // namespace internal

ForceController::ForceController(const ControllerOptions& options) : options_(options) {
  const std::string name(ControllerName(options.kind));
  RequirePositive(options.period, "period (control period T) [s]");
  const AdmittanceGains& g = options.gains;
  bool any_force_axis = false;
  for (int i = 0; i < 6; ++i) {
    const std::string axis = kAxisNames[static_cast<std::size_t>(i)];
    RequirePositive(g.m(i), "m[" + axis + "] (virtual mass)");
    RequirePositive(g.b(i), "b[" + axis + "] (damping)");
    RequireNonNegative(g.k(i), "k[" + axis + "] (stiffness)");
    RequireNonNegative(g.ki(i), "ki[" + axis + "] (integral gain)");
    if (!options.force_axes[static_cast<std::size_t>(i)]) continue;
    any_force_axis = true;
    if (options.kind == ControllerKind::kPositionAdaptive && g.k(i) <= 0.0) {
      throw InputError(fmt::format(
          "controller pos-adaptive: k[{}] = {} must be > 0 (Eq. 14 divides the compensation by k)", axis, g.k(i)));
    }
  }
  if (!any_force_axis) throw InputError("controller: force_axes selects no axis (expected at least the tool z axis)");

  const ProtectionOptions& p = options.protection;
  RequirePositive(p.contact_threshold, "protection.contact_threshold [N]");
  RequirePositive(p.soft_force_limit, "protection.soft_force_limit [N]");
  RequirePositive(p.hard_force_limit, "protection.hard_force_limit [N]");
  if (!(p.contact_threshold < p.soft_force_limit && p.soft_force_limit < p.hard_force_limit)) {
    throw InputError(fmt::format(
        "controller: force limits must satisfy contact threshold < soft limit < hard limit, got {} N, {} N, {} N",
        p.contact_threshold, p.soft_force_limit, p.hard_force_limit));
  }
  RequirePositive(p.integral_limit, "protection.integral_limit [N]");
  for (int i = 0; i < 6; ++i) {
    RequirePositive(p.max_velocity(i), fmt::format("protection.max_velocity[{}]", kAxisNames[static_cast<std::size_t>(i)]));
  }
  RequirePositive(p.approach_speed, "protection.approach_speed [m/s]");
  if (!(p.integral_zone > 0.0)) {
    throw InputError(fmt::format("controller: protection.integral_zone = {} N must be > 0", p.integral_zone));
  }
  RequirePositive(p.max_reading_age, "protection.max_reading_age [s]");
  RequirePositive(p.force_band, "protection.force_band [N]");
  RequirePositive(p.max_out_of_band_time, "protection.max_out_of_band_time [s]");
  RequirePositive(p.retract_speed, "protection.retract_speed [m/s]");
  RequireNonNegative(p.retract_distance, "protection.retract_distance [m]");
  ValidatePlant(options.plant);

  if (options.enforce_stability_bound) {
    for (int i = 0; i < 6; ++i) {
      if (!options.force_axes[static_cast<std::size_t>(i)]) continue;
      const internal::AxisGains axis{g.m(i), g.b(i), g.k(i), g.ki(i)};
      const StabilityReport report = AnalyzeAxisStability(options.kind, axis, options.period, options.plant);
      if (!report.stable) {
        throw InputError(fmt::format(
            "controller {}: gains on axis {} are unstable for k_e = {} N/m at T = {} s: k_i = {} 1/s, but the "
            "discrete closed loop needs k_i < {:.6g} 1/s and the continuous Routh bound (Eq. 28) is "
            "k_i < {:.6g} 1/s{}",
            name, kAxisNames[static_cast<std::size_t>(i)], options.plant.environment_stiffness, options.period,
            g.ki(i), report.discrete_bound_ki, report.continuous_bound_ki,
            report.discrete_bound_ki <= 0.0 ? " (m, b, k are unstable at this period even without k_i: raise m or b, "
                                              "or shorten T)"
                                            : ""));
      }
    }
  }
}

Vector6d ForceController::IntegralForce() const noexcept {
  Vector6d out = Vector6d::Zero();
  if (options_.kind == ControllerKind::kAdmittance) return out;
  for (int i = 0; i < 6; ++i) out(i) = options_.gains.ki(i) * axes_[static_cast<std::size_t>(i)].integral;
  return out;
}

void ForceController::Reset() noexcept {
  axes_ = {};
  command_ = ControlCommand{};
  retracting_ = false;
  retract_cause_ = ControlStatus::kFreeSpace;
  retract_target_ = 0.0;
  contact_made_ = false;
  out_of_band_since_ = -1.0;
}

void ForceController::Retract(ControlStatus cause) noexcept {
  retracting_ = true;
  retract_cause_ = cause;
  retract_target_ = axes_[2].offset - options_.protection.retract_distance;
  for (auto& axis : axes_) {
    axis.integral = 0.0;
    axis.previous_error = 0.0;
  }
}

ControlStatus ForceController::CheckReading(double now, const ForceReading& reading,
                                            const Vector6d& desired_wrench) noexcept {
  const ProtectionOptions& p = options_.protection;
  // A NaN would poison the state for good: always checked, also with protections off.
  if (!reading.wrench.allFinite() || !std::isfinite(reading.stamp) || !std::isfinite(now) ||
      !desired_wrench.allFinite()) {
    return ControlStatus::kRetractNaN;
  }
  if (!p.enabled) return ControlStatus::kFreeSpace;
  if (now - reading.stamp > p.max_reading_age) return ControlStatus::kRetractStale;
  bool touching = false;
  bool out_of_band = false;
  for (int i = 0; i < 6; ++i) {
    if (!options_.force_axes[static_cast<std::size_t>(i)]) continue;
    const double force = reading.wrench(i);
    if (std::abs(force) > p.hard_force_limit) return ControlStatus::kRetractHardLimit;
    touching = touching || std::abs(force) >= p.contact_threshold;
    if (std::abs(desired_wrench(i) - force) > p.force_band) out_of_band = true;
  }
  if (touching) contact_made_ = true;
  // Out of the band counts only once contact was made (the approach is not a fault).
  if (contact_made_ && out_of_band) {
    if (out_of_band_since_ < 0.0) out_of_band_since_ = now;
    if (now - out_of_band_since_ > p.max_out_of_band_time) return ControlStatus::kRetractOutOfBand;
  } else {
    out_of_band_since_ = -1.0;
  }
  return ControlStatus::kFreeSpace;
}

ControlStatus ForceController::Step(double now, const ForceReading& reading, const Vector6d& desired_wrench,
                                    ControlCommand* command) noexcept {
  const ProtectionOptions& p = options_.protection;
  const double period = options_.period;
  if (!retracting_) {
    const ControlStatus fault = CheckReading(now, reading, desired_wrench);
    if (IsRetract(fault)) Retract(fault);
  }

  if (retracting_) {
    // Latched: move back along -z (away from the surface) at retract_speed to the target,
    // hold every other axis where it is.
    for (int i = 0; i < 6; ++i) {
      auto& axis = axes_[static_cast<std::size_t>(i)];
      const double before = axis.velocity;
      if (i == 2) {
        const double step = std::min(p.retract_speed * period, axis.offset - retract_target_);
        axis.velocity = step > 0.0 ? -step / period : 0.0;
        axis.offset += axis.velocity * period;
      } else {
        axis.velocity = 0.0;
      }
      command_.acceleration(i) = (axis.velocity - before) / period;
      command_.offset(i) = axis.offset;
      command_.velocity(i) = axis.velocity;
    }
    command_.status = retract_cause_;
    if (command != nullptr) *command = command_;
    return retract_cause_;
  }

  constexpr double kInf = std::numeric_limits<double>::infinity();
  bool in_contact = false;
  bool soft_limited = false;
  bool velocity_limited = false;
  for (int i = 0; i < 6; ++i) {
    const std::size_t a = static_cast<std::size_t>(i);
    internal::AxisLawState& axis = axes_[a];
    if (!options_.force_axes[a]) {
      axis = {};
      command_.acceleration(i) = 0.0;
      command_.offset(i) = 0.0;
      command_.velocity(i) = 0.0;
      continue;
    }
    const double force = reading.wrench(i);
    const internal::AxisGains gains{options_.gains.m(i), options_.gains.b(i), options_.gains.k(i),
                                    options_.gains.ki(i)};
    double v_min = -kInf;
    double v_max = kInf;
    bool integrate = true;
    double integral_limit = kInf;
    if (p.enabled) {
      v_min = -p.max_velocity(i);
      v_max = p.max_velocity(i);
      integral_limit = p.integral_limit;
      const bool touching = std::abs(force) >= p.contact_threshold;
      in_contact = in_contact || touching;
      // Soft limit: no further motion in the direction of the force (into the surface for
      // a press); the tool may still back off. The integral is frozen meanwhile.
      const bool soft = std::abs(force) > p.soft_force_limit;
      if (soft) {
        soft_limited = true;
        if (force > 0.0) v_max = 0.0;
        if (force < 0.0) v_min = 0.0;
      }
      // Out of contact the tool seeks the surface no faster than the approach speed, which
      // bounds the impact (the contact overshoot) whatever the gains.
      if (!touching) {
        const double limit = std::min(p.approach_speed, p.max_velocity(i));
        if (desired_wrench(i) > 0.0) v_max = limit;
        if (desired_wrench(i) < 0.0) v_min = -limit;
      }
      // Anti-windup: integrate only in contact and not while saturated.
      integrate = touching && !soft && std::abs(desired_wrench(i) - force) < p.integral_zone;
    }
    const internal::AxisStep step = internal::AdvanceAxis(options_.kind, gains, period, desired_wrench(i) - force,
                                                          integrate, integral_limit, v_min, v_max, &axis);
    command_.acceleration(i) = step.acceleration;
    command_.offset(i) = axis.offset;
    command_.velocity(i) = axis.velocity;
    // Clipping to the approach speed in free space is the approach, not a limit event.
    velocity_limited = velocity_limited || (step.velocity_clipped && (!p.enabled || std::abs(force) >= p.contact_threshold));
  }

  ControlStatus status = ControlStatus::kFreeSpace;
  if (soft_limited) {
    status = ControlStatus::kSoftLimited;
  } else if (velocity_limited) {
    status = ControlStatus::kVelocityLimited;
  } else if (in_contact || !p.enabled) {
    status = ControlStatus::kInContact;
  }
  command_.status = status;
  if (command != nullptr) *command = command_;
  return status;
}

}  // namespace glide::control
