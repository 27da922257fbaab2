#pragma once
// The locally modulated dynamical system (LMDS) of the paper's Section 2.1 and
// Algorithm 1, with the resolutions of docs/method.md section 2:
//
//   g(x) = kappa * s(x) * R(x) f(x) + u_c(x),   f(x) = -n(x)                 (Eq. 2, 3, 6)
//   v_d = x* - x,  p = (I - n n^T) v_d,  mu = (-n) x p / |(-n) x p|
//   w = theta * (1 - tanh(v (Gamma - r_tool))),  theta = angle(-n, p) = pi/2     (Eq. 4)
//   R = I + sin(w) K + (1 - cos(w)) K^2,  K = [mu]_x                              (Eq. 5)
//   s(x) = min(1, |x* - x| / taper_radius)            speed taper: reach and hold x*
//   u_c(x) = -k_c b tanh((Gamma - r_tool) / b) n      contact-keeping normal term
//   then the landing: the speed toward the level set, -n.g, at most
//   v_land + lambda max(0, Gamma - r_tool - delta)    (the field's error band delta)
//   and the feed: the tangential speed at most v_feed (1 + max(0, Gamma - r_tool - delta) / delta)
//
// Positions and velocities in the base frame [m], [m/s]; n is the outward unit normal
// (Gamma > 0 above the surface). Departures from the paper's text, and why:
//  - v_d = x* - x (the text's x - x* drives the tool away from the target);
//  - the speed taper s: the text's constant speed kappa circles x* instead of stopping;
//  - the target is first projected onto the level set Gamma = r_tool (Newton steps along
//    the normal), the set the tool centre of a tool of radius r_tool slides on;
//  - near the singular line p = 0 (straight above or below x*) mu has no direction; there
//    the modulation blends smoothly to the pure normal motion (w -> 0 above the level set,
//    w -> pi below it, both move straight toward x*): with t = tanh(v (Gamma - r_tool)) and
//    c = |p| / sqrt(|p|^2 + eps^2), w = theta (1 - t / (|t| + (1 - |t|) c)), which is the
//    paper's theta (1 - t) for c = 1 (|p| >> eps, i.e. everywhere but within a few eps of
//    the line) and keeps w = theta exactly on the level set; see LmdsOptions::singular_radius;
//  - u_c: v = 20 makes the level set only weakly attracting, and the taper s removes even
//    that at x*; u_c pulls Gamma toward r_tool at rate k_c, is zero on the level set
//    (condition (7) holds exactly) and points toward the surface in free space.
//  - the landing: the paper's system reaches the level set at several cm/s, and the true
//    surface lies anywhere within the field's error band of it, so the first touch would be
//    an impact. Within the band the normal speed is capped at v_land (the controller's
//    approach speed, whose overshoot bound docs/method.md derives), above it the cap grows
//    by lambda per metre; the tangential part is untouched and g.n < 0 stays in free space.
//  - the feed: kappa = 0.2 m/s slides the tool at up to 20 cm/s, ten times a polishing
//    feed (1-5 cm/s), and the force loop can follow the true surface's departures from the field
//    only at the feed's rate; within the band the tangential speed is capped at v_feed,
//    the cap growing in proportion to the height above the band (no effect a few band
//    widths up). The direction is kept, so the path is the paper's, travelled slower.
// The evaluation per call allocates nothing and never throws; the constructor validates
// everything once.

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <fmt/format.h>

#include "io/error.h"
#include "surface/distance_field.h"

namespace glide {

/// Anything with `FieldSample Evaluate(const Eigen::Vector3d&) const noexcept`:
/// DistanceField in production, analytic fields in tests (no virtual call either way).
template <class F>
concept DistanceFieldLike = requires(const F& field, const Eigen::Vector3d& x) {
  { field.Evaluate(x) } noexcept -> std::same_as<FieldSample>;
};

struct LmdsOptions {
  double kappa = 0.2;               // [m/s]  velocity scaling (Eq. 3), the paper's 0.2
  double v = 20.0;                  // [1/m]  rotation speed coefficient (Eq. 4), the paper's 20
  double taper_radius = 0.01;       // [m]    speed tapers as min(1, |x* - x| / taper_radius)
  double tool_radius = 0.0;         // [m]    tool centre follows Gamma = tool_radius (0: point contact)
  double contact_gain = 10.0;       // [1/s]  k_c of the contact-keeping term (0 disables it)
  double contact_band = 0.002;      // [m]    b: the contact term saturates at k_c * b [m/s]
  double singular_radius = 0.001;   // [m]    |p| scale of the blend at the singular line p = 0
  double max_target_offset = 0.01;  // [m]    |Gamma(x*) - tool_radius| above which x* is refused
  double landing_speed = 0.007;     // [m/s]  v_land: cap of the speed toward the level set within the band (0: off;
                                    //        glide plan and run take the controller's ApproachSpeed)
  double landing_band = 0.001;      // [m]    delta: the field's error band around the level set
  double landing_rate = 30.0;       // [1/s]  lambda: above the band the cap grows by this per metre of height
  double feed = 0.02;               // [m/s]  v_feed: cap of the tangential speed within the band (0: off)
  int projection_iterations = 30;   //        Newton steps when projecting x* onto the level set
  double projection_tolerance = 1e-5;  // [m] |Gamma - tool_radius| accepted after projection (above the
                                       //     float fast path's rounding of Gamma)
};

enum class LmdsStatus : std::uint8_t {
  kOk = 0,
  kFieldUntrusted = 1,  // the field reported kOutsideTrustedRegion or kWeakGradient: velocity is 0
};

/// Everything one evaluation computes.
struct LmdsState {
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();        // g(x) [m/s], base frame
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();           // modulation rotation R(x) (Eq. 5)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();           // mu, unit, orthogonal to n
  double angle = 0.0;                                        // w [rad], in [0, pi]
  double speed_scale = 0.0;                                  // s(x) in [0, 1]
  Eigen::Vector3d tool_axis = -Eigen::Vector3d::UnitZ();     // desired tool axis: -n(x)
  FieldSample field;                                         // Gamma, gradient, n, status at x
  LmdsStatus status = LmdsStatus::kOk;
};

namespace internal {

/// Cross-product matrix [a]_x, so that [a]_x b = a x b.
inline Eigen::Matrix3d Skew(const Eigen::Vector3d& a) noexcept {
  Eigen::Matrix3d k;
  k << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return k;
}

/// Rodrigues' formula (Eq. 5): rotation by `angle` [rad] about the unit `axis`.
inline Eigen::Matrix3d Rodrigues(const Eigen::Vector3d& axis, double angle) noexcept {
  const Eigen::Matrix3d k = Skew(axis);
  return Eigen::Matrix3d::Identity() + std::sin(angle) * k + (1.0 - std::cos(angle)) * (k * k);
}

/// A unit vector orthogonal to the unit vector n (deterministic).
inline Eigen::Vector3d AnyOrthogonal(const Eigen::Vector3d& n) noexcept {
  const Eigen::Vector3d helper =
      std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return n.cross(helper).normalized();
}

/// The singular-line blend of tanh's value t in (-1, 1) with weight c in [0, 1]:
/// t / (|t| + (1 - |t|) c). c = 1 gives t (the paper's modulation), c = 0 gives sgn(t)
/// (pure normal motion toward x*); odd, increasing in t, |value| <= 1, slope 1/c at t = 0
/// (Lipschitz for c > 0, so the level set stays a smooth attractor).
inline double SingularBlend(double t, double c) noexcept {
  if (t == 0.0) return 0.0;
  const double a = std::abs(t);
  return t / (a + (1.0 - a) * c);
}

inline std::string FormatPoint(const Eigen::Vector3d& x) {
  return fmt::format("({:.4f}, {:.4f}, {:.4f})", x.x(), x.y(), x.z());
}

/// Refuses `what` ("start", "target", a step) at x, which lies in unknown space: the data
/// never observed it, so the field says nothing there (surface/observed_space.h).
/// @throws SafetyError, always.
[[noreturn]] inline void RefuseUnknownSpace(const char* what, const Eigen::Vector3d& x) {
  throw SafetyError(fmt::format("{} {} is in unknown space: the capture saw neither surface nor free space there "
                                "(behind the surface, beyond what the camera saw, or outside the field's domain); "
                                "refusing to plan through it",
                                what, FormatPoint(x)));
}

}  // namespace internal

/// Desired tool orientation R_base_tool at a point with outward normal n: the tool z axis
/// along -n (pressing into the surface), the tool x axis along `heading` projected onto
/// the tangent plane (any tangent direction if heading is parallel to n). Columns are
/// the tool axes in the base frame.
inline Eigen::Matrix3d DesiredToolRotation(const Eigen::Vector3d& n, const Eigen::Vector3d& heading) noexcept {
  const Eigen::Vector3d z = -n.normalized();
  Eigen::Vector3d x = heading - z * z.dot(heading);
  const double norm = x.norm();
  x = norm > 1e-12 ? Eigen::Vector3d(x / norm) : internal::AnyOrthogonal(z);
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  return r;
}

/// Checks LmdsOptions. @throws InputError naming the first bad field.
void ValidateLmdsOptions(const LmdsOptions& options);

/// The landing band delta for a field whose held-out residual RMS is `heldout_rms_m` [m]
/// (the fit's own validation: where the surface lies around the zero set, noise included):
/// that RMS within [0.5 mm, 5 mm]; 1 mm when it is unknown (NaN).
double LandingBand(double heldout_rms_m);

/// Projects x onto the level set Gamma = level by Newton steps along the gradient,
/// x <- x - (Gamma(x) - level) grad / |grad|^2, for as long as the residual shrinks (down
/// to the field's rounding) and at most `iterations` steps. @throws InputError (naming
/// `what`) if the field is untrusted along the way or the best residual exceeds
/// `tolerance` [m].
template <DistanceFieldLike Field>
Eigen::Vector3d ProjectOntoLevelSet(const Field& field, const Eigen::Vector3d& x, double level, int iterations,
                                    double tolerance, const std::string& what) {
  Eigen::Vector3d y = x;
  Eigen::Vector3d best = x;
  double best_residual = std::numeric_limits<double>::infinity();
  for (int i = 0; i <= iterations; ++i) {
    const FieldSample s = field.Evaluate(y);
    if (s.status != FieldStatus::kOk) {
      throw InputError(fmt::format("{} {}: projecting onto the surface left the field's trusted region at {}", what,
                                   internal::FormatPoint(x), internal::FormatPoint(y)));
    }
    const double residual = std::abs(s.gamma - level);
    if (!(residual < best_residual)) break;  // no progress: the field's rounding is reached
    best_residual = residual;
    best = y;
    if (residual <= 1e-6 * tolerance) break;
    const double g2 = s.gradient.squaredNorm();
    if (!(g2 > 0.0) || !std::isfinite(g2)) break;
    y -= (s.gamma - level) / g2 * s.gradient;
  }
  if (best_residual <= tolerance) return best;
  throw InputError(fmt::format("{} {}: Newton projection onto the level set Gamma = {} m did not converge (residual {:.2e} m)",
                               what, internal::FormatPoint(x), level, best_residual));
}

/// The LMDS around one target. Holds a pointer to the field: the field must outlive it.
template <DistanceFieldLike Field>
class Lmds {
 public:
  /// Validates the options, checks the target (not in unknown space, within
  /// max_target_offset of the level set Gamma = tool_radius) and projects it onto that
  /// level set. @throws SafetyError for a target in unknown space; InputError naming what
  /// else is wrong.
  Lmds(const Field& field, const Eigen::Vector3d& target, const LmdsOptions& options = {})
      : field_(&field), requested_target_(target), options_(options) {
    ValidateLmdsOptions(options_);
    if (!target.allFinite()) throw InputError("Lmds: target has a non-finite coordinate");
    const FieldSample s = field.Evaluate(target);
    if (s.status == FieldStatus::kOutsideTrustedRegion) internal::RefuseUnknownSpace("target", target);
    if (s.status != FieldStatus::kOk) {
      throw InputError(fmt::format("target {}: the field has no reliable normal there (gradient too weak)",
                                   internal::FormatPoint(target)));
    }
    const double offset = s.gamma - options_.tool_radius;
    if (std::abs(offset) > options_.max_target_offset) {
      throw InputError(fmt::format(
          "target {} is {:.4f} m off the surface (Gamma - tool_radius = {:.4f} m, limit {:.4f} m): a target must lie "
          "on the surface",
          internal::FormatPoint(target), std::abs(offset), offset, options_.max_target_offset));
    }
    target_ = ProjectOntoLevelSet(field, target, options_.tool_radius, options_.projection_iterations,
                                  options_.projection_tolerance, "target");
  }

  /// g(x) and the quantities behind it. Allocation-free, noexcept. Where the field is
  /// untrusted the velocity is zero and status says why.
  [[nodiscard]] LmdsState Evaluate(const Eigen::Vector3d& x) const noexcept { return Evaluate(x, field_->Evaluate(x)); }

  /// The same with the field's sample at x already at hand (`field` must be field().Evaluate(x)):
  /// a caller that needed Gamma first, or whose target moved since the field was read, does not
  /// evaluate the field twice.
  [[nodiscard]] LmdsState Evaluate(const Eigen::Vector3d& x, const FieldSample& field) const noexcept {
    LmdsState out;
    out.field = field;
    const Eigen::Vector3d& n = out.field.normal;
    out.tool_axis = -n;
    if (out.field.status != FieldStatus::kOk) {
      out.status = LmdsStatus::kFieldUntrusted;
      return out;
    }
    const Eigen::Vector3d v_d = target_ - x;
    const double distance = v_d.norm();
    out.speed_scale = std::min(1.0, distance / options_.taper_radius);

    const Eigen::Vector3d f = -n;                    // nominal DS: straight toward the surface
    const Eigen::Vector3d p = v_d - n * n.dot(v_d);  // tangential direction to the target
    const Eigen::Vector3d axis = f.cross(p);
    const double axis_norm = axis.norm();            // = |p| since p is orthogonal to n
    const double p_norm = p.norm();
    // Blend toward the singular line: c = 1 far from it (the paper's w), c -> 0 at p = 0.
    const double eps = options_.singular_radius;
    const double c = eps > 0.0 ? p_norm / std::sqrt(p_norm * p_norm + eps * eps) : (p_norm > 0.0 ? 1.0 : 0.0);
    const double t = std::tanh(options_.v * (out.field.gamma - options_.tool_radius));
    // theta = angle(-n, p) = pi/2 exactly, p being orthogonal to n (Algorithm 1, line 6).
    constexpr double kTheta = std::numbers::pi / 2.0;
    out.angle = kTheta * (1.0 - internal::SingularBlend(t, c));
    out.axis = axis_norm > 1e-300 && p_norm > 1e-15 * (1.0 + distance) ? Eigen::Vector3d(axis / axis_norm)
                                                                         : internal::AnyOrthogonal(n);
    out.R = internal::Rodrigues(out.axis, out.angle);

    out.velocity = (options_.kappa * out.speed_scale) * (out.R * f);
    if (options_.contact_gain > 0.0) {
      const double b = options_.contact_band;
      out.velocity -= (options_.contact_gain * b * std::tanh((out.field.gamma - options_.tool_radius) / b)) * n;
    }
    if (options_.landing_speed > 0.0) {
      const double height = out.field.gamma - options_.tool_radius;
      const double cap =
          options_.landing_speed + options_.landing_rate * std::max(0.0, height - options_.landing_band);
      const double toward = -out.velocity.dot(n);
      if (toward > cap) out.velocity += (toward - cap) * n;
    }
    if (options_.feed > 0.0) {
      const double height = out.field.gamma - options_.tool_radius;
      const double band = std::max(options_.landing_band, 1e-6);
      const double cap = options_.feed * (1.0 + std::max(0.0, height - band) / band);
      const Eigen::Vector3d tangential = out.velocity - n * n.dot(out.velocity);
      const double speed = tangential.norm();
      if (speed > cap) out.velocity -= (1.0 - cap / speed) * tangential;
    }
    return out;
  }

  /// g(x) alone; false (and zero velocity) where the field is untrusted.
  [[nodiscard]] bool Velocity(const Eigen::Vector3d& x, Eigen::Vector3d& velocity) const noexcept {
    const LmdsState s = Evaluate(x);
    velocity = s.velocity;
    return s.status == LmdsStatus::kOk;
  }

  /// Moves the attractor to x, which the caller guarantees lies on the level set Gamma =
  /// tool_radius in trusted space (a point of a coverage path: planning/coverage.h). No
  /// check, no projection: a moving attractor is updated every step.
  void MoveTarget(const Eigen::Vector3d& x) noexcept { target_ = x; }

  [[nodiscard]] const Field& field() const { return *field_; }
  /// x* projected onto Gamma = tool_radius [m].
  [[nodiscard]] const Eigen::Vector3d& target() const { return target_; }
  /// x* as given [m].
  [[nodiscard]] const Eigen::Vector3d& requested_target() const { return requested_target_; }
  [[nodiscard]] const LmdsOptions& options() const { return options_; }

 private:
  const Field* field_;
  Eigen::Vector3d requested_target_;
  Eigen::Vector3d target_;
  LmdsOptions options_;
};

}  // namespace glide
