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

namespace {

// The damping on tool z: scheduled for `stiffness` with the contact transition on, the
// fixed b otherwise.
double ZDamping(const ControllerOptions& options, double stiffness) {
  if (options.protection.enabled && options.contact.enabled) {
    return ScheduledDamping(options.gains.m(2), options.gains.k(2), options.contact.damping_ratio, stiffness);
  }
  return options.gains.b(2);
}

}  // namespace

double ApproachSpeed(const ControllerOptions& options, double desired_force) {
  return std::min(options.protection.approach_speed,
                  std::abs(desired_force) / ZDamping(options, options.plant.stiffness_max));
}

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

  const ContactOptions& c = options.contact;
  RequireNonNegative(c.tare_time, "contact.tare_time [s]");
  if (c.confirm_ticks < 1 || c.confirm_ticks > 100) {
    throw InputError(fmt::format("controller: contact.confirm_ticks = {} must be in [1, 100]", c.confirm_ticks));
  }
  RequirePositive(c.damping_ratio, "contact.damping_ratio");
  RequirePositive(c.prior_spread, "contact.prior_spread [m]");
  RequirePositive(c.tracking_budget, "contact.tracking_budget [N]");
  RequireNonNegative(c.unresolved_slope, "contact.unresolved_slope");

  if (options.enforce_stability_bound) {
    for (int i = 0; i < 6; ++i) {
      if (!options.force_axes[static_cast<std::size_t>(i)]) continue;
      const internal::AxisGains axis{g.m(i), g.b(i), g.k(i), g.ki(i)};
      const std::string axis_name = kAxisNames[static_cast<std::size_t>(i)];
      if (ContactActive() && i == 2) {
        const RangeStabilityReport range = AnalyzeStiffnessRange(options.kind, axis, options.period, options.plant, c);
        if (!range.stable) {
          throw InputError(fmt::format(
              "controller {}: at T = {} s the gains cannot hold the stiffness range [{}, {}] N/m on axis {}: at k_e = "
              "{:.0f} N/m with the damping scheduled for k_hat = {:.0f} N/m (b = {:.1f} N s/m) the discrete closed "
              "loop has spectral radius {:.4f} and needs k_i < {:.6g} 1/s (k_i = {} 1/s); shorten T, raise m, or "
              "narrow the range",
              name, options.period, options.plant.stiffness_min, options.plant.stiffness_max, axis_name,
              range.stiffness, range.estimate, range.damping, range.report.spectral_radius,
              range.report.discrete_bound_ki, g.ki(i)));
        }
        continue;
      }
      const StabilityReport report = AnalyzeAxisStability(options.kind, axis, options.period, options.plant);
      if (!report.stable) {
        throw InputError(fmt::format(
            "controller {}: gains on axis {} are unstable for k_e = {} N/m at T = {} s: k_i = {} 1/s, but the "
            "discrete closed loop needs k_i < {:.6g} 1/s and the continuous Routh bound (Eq. 28) is "
            "k_i < {:.6g} 1/s{}",
            name, axis_name, options.plant.environment_stiffness, options.period, g.ki(i),
            report.discrete_bound_ki, report.continuous_bound_ki,
            report.discrete_bound_ki <= 0.0 ? " (m, b, k are unstable at this period even without k_i: raise m or b, "
                                              "or shorten T)"
                                            : ""));
      }
    }
  }
  Reset();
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
  start_time_ = std::numeric_limits<double>::quiet_NaN();
  tared_ = !ContactActive() || options_.contact.tare_time <= 0.0;
  tare_sum_.setZero();
  tare_count_ = 0;
  tare_.setZero();
  touching_ = false;
  touching_run_ = 0;
  contact_confirmed_ = false;
  contact_height_ = std::numeric_limits<double>::quiet_NaN();
  lift_ = 0.0;
  previous_depth_ = 0.0;
  rising_ = false;
  rise_origin_ = rise_w_ = rise_z_ = rise_f_ = rise_zz_ = rise_zf_ = 0.0;
  stiffness_estimate_ = options_.plant.stiffness_max;
  feed_scale_ = 1.0;
}

double ForceController::damping(int axis) const noexcept {
  return axis == 2 ? ZDamping(options_, stiffness_estimate_) : options_.gains.b(axis);
}

void ForceController::UpdateTare(double now, const ForceReading& reading) noexcept {
  if (tared_) return;
  if (std::isnan(start_time_)) start_time_ = now;
  if (reading.wrench.allFinite()) {
    tare_sum_ += reading.wrench;
    ++tare_count_;
  }
  if (now - start_time_ >= options_.contact.tare_time - 1e-12) {
    tared_ = true;
    if (tare_count_ > 0) tare_ = tare_sum_ / static_cast<double>(tare_count_);
  }
}

void ForceController::UpdateStiffness(double depth, double force, double desired) noexcept {
  if (!rising_) return;
  const double z = depth - rise_origin_;
  rise_w_ += 1.0;
  rise_z_ += z;
  rise_f_ += force;
  rise_zz_ += z * z;
  rise_zf_ += z * force;
  const double variance = rise_zz_ - rise_z_ * rise_z_ / rise_w_;
  const double covariance = rise_zf_ - rise_z_ * rise_f_ / rise_w_;
  const double prior = options_.contact.prior_spread * options_.contact.prior_spread;
  const double k_hat = (prior * options_.plant.stiffness_max + covariance) / (prior + variance);
  stiffness_estimate_ = std::clamp(k_hat, options_.plant.stiffness_min, options_.plant.stiffness_max);
  if (force >= desired - options_.protection.integral_zone) rising_ = false;  // the rise is over: k_hat held
}

void ForceController::UpdateFeedScale(const ReferenceMotion& reference) noexcept {
  const ContactOptions& c = options_.contact;
  if (!contact_confirmed_ || rising_ || c.unresolved_slope <= 0.0) {
    feed_scale_ = 1.0;
    return;
  }
  // The reference's speed along the surface this tick was feed_scale_ times the plan's.
  const double planned = std::hypot(reference.velocity(0), reference.velocity(1)) / feed_scale_;
  const double limit = c.tracking_budget / (damping(2) * c.unresolved_slope);
  feed_scale_ = planned > limit ? std::max(limit / planned, kMinFeedScale) : 1.0;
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
  touching_ = touching;
  // With the contact transition, contact is made once confirmed (one noisy reading is not).
  if (ContactActive() ? contact_confirmed_ : touching) contact_made_ = true;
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
  return Step(now, reading, desired_wrench, ReferenceMotion{}, command);
}

ControlStatus ForceController::Step(double now, const ForceReading& raw, const Vector6d& desired_wrench,
                                    const ReferenceMotion& reference, ControlCommand* command) noexcept {
  const ProtectionOptions& p = options_.protection;
  const double period = options_.period;
  const bool transition = ContactActive();
  if (transition) UpdateTare(now, raw);
  ForceReading reading = raw;
  reading.wrench -= tare_;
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
    command_.offset(2) -= lift_;
    command_.status = retract_cause_;
    if (command != nullptr) *command = command_;
    return retract_cause_;
  }

  if (!tared_) {
    // Taring: the offset is held at zero while the bias is measured.
    command_ = ControlCommand{};
    if (command != nullptr) *command = command_;
    return ControlStatus::kFreeSpace;
  }

  constexpr double kInf = std::numeric_limits<double>::infinity();
  bool in_contact = false;
  bool soft_limited = false;
  bool velocity_limited = false;
  if (transition) {
    // First contact: confirm_ticks touching readings in a row. From then on the reference
    // is held at its height of that moment (the lift), so the force loop alone sets how far
    // the tool goes in; the stiffness is estimated over the rise that follows.
    touching_run_ = touching_ ? touching_run_ + 1 : 0;
    if (!contact_confirmed_ && touching_run_ >= options_.contact.confirm_ticks) {
      contact_confirmed_ = true;
      contact_height_ = reference.height;
      rising_ = true;
      rise_origin_ = previous_depth_;
    }
    if (contact_confirmed_ && std::isfinite(contact_height_) && std::isfinite(reference.height)) {
      lift_ = std::max(0.0, contact_height_ - reference.height);
    }
    if (contact_confirmed_) UpdateStiffness(previous_depth_, reading.wrench(2), desired_wrench(2));
  }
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
    const internal::AxisGains gains{options_.gains.m(i), damping(i), options_.gains.k(i), options_.gains.ki(i)};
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
      // bounds the impact (the contact overshoot) whatever the gains. With the transition on,
      // the reference's own speed toward the surface counts against it.
      if (!touching) {
        double limit = std::min(p.approach_speed, p.max_velocity(i));
        if (transition) {
          const double toward = desired_wrench(i) >= 0.0 ? reference.velocity(i) : -reference.velocity(i);
          limit = std::clamp(limit - toward, 0.0, limit);
        }
        if (desired_wrench(i) > 0.0) v_max = std::min(v_max, limit);
        if (desired_wrench(i) < 0.0) v_min = std::max(v_min, -limit);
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
  command_.offset(2) -= lift_;
  // The depth of the commanded tool below the planned contact level, what the next
  // reading answers to (the stiffness estimate's regressor).
  previous_depth_ = command_.offset(2) - (std::isfinite(reference.height) ? reference.height : 0.0);

  ControlStatus status = ControlStatus::kFreeSpace;
  if (soft_limited) {
    status = ControlStatus::kSoftLimited;
  } else if (velocity_limited) {
    status = ControlStatus::kVelocityLimited;
  } else if (in_contact || !p.enabled) {
    status = ControlStatus::kInContact;
  }
  command_.status = status;
  if (transition) UpdateFeedScale(reference);
  if (command != nullptr) *command = command_;
  return status;
}

}  // namespace glide::control
