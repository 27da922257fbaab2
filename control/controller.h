#pragma once
// Force controllers of the paper's Section 3 behind one interface (docs/method.md,
// section 3): integral adaptive admittance (Eq. 19-21), plain admittance (K_i = 0),
// position-compensation adaptive impedance (Eq. 13-14) and velocity-compensation adaptive
// impedance (Eq. 15-16).
//
// Frames and signs. Everything is in the tool frame; its z axis is the pressing
// direction (-n, into the surface). A wrench is the one the tool applies to the workpiece,
// so a press reads +F_z (compressive forces positive, glide's convention: F_d = +10 N).
// The controller works on the compliant offset e = X_c - X_d (commanded minus reference
// pose, tool frame): with it Eq. 19 reads M e'' + B e' + K e = (F_d - F_e) + K_i int(F_d - F_e),
// so the tool goes further in while F_e < F_d and backs off while F_e > F_d.
//
// Set-up (MakeController) validates everything once and throws; Step() is noexcept,
// allocates nothing and returns a status.

#include <array>
#include <cstdint>
#include <limits>
#include <string_view>

#include <Eigen/Core>

namespace glide::control {

using Vector6d = Eigen::Matrix<double, 6, 1>;

enum class ControllerKind : std::uint8_t {
  kIntegralAdaptiveAdmittance,  // "iaac": Eq. 19-21
  kAdmittance,                  // "admittance": Eq. 19 with K_i = 0
  kPositionAdaptive,            // "pos-adaptive": Eq. 13-14
  kVelocityAdaptive,            // "vel-adaptive": Eq. 15-16
};

/// "iaac", "admittance", "pos-adaptive", "vel-adaptive".
std::string_view ControllerName(ControllerKind kind) noexcept;

struct ControllerOptions;
/// The speed at which the tool meets the surface along tool z when pressing with
/// `desired_force` [m/s]: out of contact the law settles at e' = F_d / b against its damping
/// (with the contact transition on, b scheduled for stiffness_max, the estimate's prior),
/// capped by approach_speed. A planner landing no faster than this adds no impact of its
/// own (LmdsOptions::landing_speed).
double ApproachSpeed(const ControllerOptions& options, double desired_force);
/// Inverse of ControllerName. @throws InputError naming the accepted names.
ControllerKind ParseControllerKind(std::string_view name);

/// What Step() did this tick. Retract statuses latch until Reset().
enum class ControlStatus : std::uint8_t {
  kFreeSpace,          // measured force below the contact threshold; integral frozen
  kInContact,          // regulating the force
  kSoftLimited,        // above the soft force limit: motion into the surface held at zero
  kVelocityLimited,    // the commanded velocity was clipped to the velocity limit
  kRetractNaN,         // a reading was NaN or infinite: retracting
  kRetractStale,       // the reading is older than max_reading_age: retracting
  kRetractHardLimit,   // a force above the hard limit: retracting
  kRetractOutOfBand,   // |F - F_d| above the band for longer than allowed: retracting
};

/// "free", "contact", "soft_limit", "velocity_limit", "retract_nan", "retract_stale",
/// "retract_hard_limit", "retract_out_of_band".
std::string_view StatusName(ControlStatus status) noexcept;
/// True for the four retract statuses.
constexpr bool IsRetract(ControlStatus status) noexcept { return status >= ControlStatus::kRetractNaN; }

/// Diagonal gains per tool-frame axis (x, y, z, rx, ry, rz).
struct AdmittanceGains {
  Vector6d m = Vector6d::Constant(8.0);     // virtual mass [kg | kg m^2]
  Vector6d b = Vector6d::Constant(320.0);   // damping [N s/m | N m s/rad] (on force axes with the contact
                                            // schedule on, b follows the estimated stiffness instead)
  Vector6d k = Vector6d::Constant(50.0);    // stiffness [N/m | N m/rad]
  Vector6d ki = Vector6d::Constant(5.0);    // integral gain on the force error [1/s]
};

/// The default gains (docs/method.md, section 3): m = 8 kg, b = 320 N s/m (damping ratio
/// 0.8 at k_e = 5000 N/m), k = 50 N/m, k_i = 5 1/s.
AdmittanceGains DefaultGains();

/// The loop the stability check assumes: environment and robot (the paper's Assumption 1
/// and 3, plus the robot's lag and dead time which the paper leaves out).
struct PlantModel {
  double environment_stiffness = 5000.0;  // k_e [N/m] (also used for rotational force axes [N m/rad])
  double robot_lag = 0.0;                 // first-order time constant of the position loop [s]; 0 = perfect
  int robot_delay_cycles = 0;             // dead time of the robot in control periods
  // The stiffness the controller must hold with one set of gains, a soft polishing pad to a
  // stiff housing [N/m]: with the contact schedule on, the check covers the whole range.
  double stiffness_min = 1000.0;
  double stiffness_max = 50000.0;
};

/// How the controller makes contact and keeps it (docs/method.md, "Contact transition").
/// Active when both `enabled` and ProtectionOptions::enabled are true; off, the law is the
/// paper's alone (Eq. 19-21 with the fixed b), as the linear analysis assumes.
struct ContactOptions {
  bool enabled = true;
  /// [s] after Reset the readings are averaged this long into the sensor's bias, which is
  /// subtracted from every later reading; meanwhile the offset is held at 0. The tool must
  /// start out of contact. 0: no tare.
  double tare_time = 0.1;
  /// Consecutive readings at or above the contact threshold that make first contact (one
  /// noisy reading does not).
  int confirm_ticks = 2;
  /// zeta: on force axes b = 2 zeta sqrt(m (k + k_hat)), k_hat the estimated environment
  /// stiffness (stiffness_max until contact; from the contact rise by least squares).
  double damping_ratio = 0.8;
  /// [m] weight of the prior k_hat = stiffness_max in the estimate, as a spread of offsets
  /// (the estimate is (P k_max + C) / (P + V), P = prior_spread^2, C and V the centred
  /// sums of force x offset and offset^2 over the rise).
  double prior_spread = 3e-5;
  /// The feed the loop can follow (docs/method.md, "The feed the force loop can follow").
  /// A true surface that leaves the reference's level at normal speed s' costs a force
  /// error of about b s' (b the scheduled damping): sliding at tangential speed v over a
  /// departure of slope s, b v s. Once the contact rise is over, the reference advances at
  /// FeedScale() = min(1, tracking_budget / (b unresolved_slope v_planned)) times its planned
  /// rate: the planned tangential speed v_planned is kept at or below what costs
  /// tracking_budget on a slope of unresolved_slope, the steepest angle between the true
  /// surface and the field the feed is sized for (facet edges and creases that a field fitted
  /// to noisy points rounds off). unresolved_slope = 0 turns it off.
  double tracking_budget = 1.0;    // [N]
  double unresolved_slope = 0.25;  // tan of the angle (0.25: 14 degrees)
};

/// The least FeedScale(): a replay or closed loop always moves on.
inline constexpr double kMinFeedScale = 0.01;

/// What the controller knows of the reference's own motion this tick (tool frame).
struct ReferenceMotion {
  /// d X_d / dt [m/s | rad/s], tool frame: +z is toward the surface.
  Vector6d velocity = Vector6d::Zero();
  /// The reference's height above the planned contact level (Gamma - r_tool) [m]; NaN if
  /// unknown. From first contact on the reference is never let below its height then.
  double height = std::numeric_limits<double>::quiet_NaN();
};

struct ProtectionOptions {
  bool enabled = true;                 // false: the linear law alone (stability analysis, tests)
  double contact_threshold = 1.0;      // [N] the force axis counts as in contact above this reading
  double soft_force_limit = 20.0;      // [N] above it, no commanded motion further into the surface
  double hard_force_limit = 30.0;      // [N] above it, retract
  double integral_limit = 20.0;        // [N] bound on |K_i * integral| (anti-windup)
  double integral_zone = 3.0;          // [N] integrate only while |F_d - F| is below this (anti-windup
                                       //     on the contact rise; 0 < zone, inf = always)
  Vector6d max_velocity = (Vector6d() << 0.05, 0.05, 0.05, 0.5, 0.5, 0.5).finished();  // |e'| [m/s | rad/s]
  double approach_speed = 0.01;        // [m/s] out of contact, the tool's speed toward the surface (with the
                                       //     contact transition on, the reference's own included) is kept at
                                       //     or below this (ApproachSpeed: the law's own is F_d / b below it)
  double max_reading_age = 0.025;      // [s] a reading older than this is stale
  double force_band = 5.0;             // [N] |F - F_d| allowed once contact was made
  double max_out_of_band_time = 0.5;   // [s] longer outside the band -> retract
  double retract_speed = 0.05;         // [m/s] along -z (away from the surface)
  double retract_distance = 0.02;      // [m] how far back from the offset at the fault
};

struct ControllerOptions {
  ControllerKind kind = ControllerKind::kIntegralAdaptiveAdmittance;
  double period = 0.008;  // control period T [s] (the paper's UR3: 8 ms)
  AdmittanceGains gains = DefaultGains();
  /// Axes under force control; the others are position-controlled (offset held at 0).
  std::array<bool, 6> force_axes = {false, false, true, false, false, false};
  PlantModel plant;                     // assumed for the stability check
  bool enforce_stability_bound = true;  // false only to study divergence on purpose
  ProtectionOptions protection;
  ContactOptions contact;
};

/// One force-torque reading, already in the tool frame with glide's signs.
struct ForceReading {
  Vector6d wrench = Vector6d::Zero();  // applied by the tool to the workpiece [N | N m]
  double stamp = 0.0;                  // time it was taken [s]
};

/// The controller's output for this tick: add `offset` to the reference pose.
struct ControlCommand {
  Vector6d offset = Vector6d::Zero();        // e = X_c - X_d, tool frame [m | rad]
  Vector6d velocity = Vector6d::Zero();      // e' [m/s | rad/s]
  Vector6d acceleration = Vector6d::Zero();  // e'' [m/s^2 | rad/s^2]
  ControlStatus status = ControlStatus::kFreeSpace;
};

namespace internal {

struct AxisGains {
  double m = 1.0;   // [kg]
  double b = 0.0;   // [N s/m]
  double k = 0.0;   // [N/m]
  double ki = 0.0;  // [1/s]
};

struct AxisLawState {
  double offset = 0.0;          // e [m]
  double velocity = 0.0;        // e' [m/s]
  double integral = 0.0;        // int (F_d - F_e) dt [N s]
  double previous_error = 0.0;  // [N]
};

/// One tick of one axis of law `kind` (Eq. 20-21 and the discrete Eq. 13-16), shared by the
/// controller and the stability analysis. `force_error` = F_d - F_e [N]; the integral is
/// updated only when `integrate`, and kept within |k_i * integral| <= integral_limit; the
/// new velocity is clipped to [velocity_min, velocity_max].
struct AxisStep {
  double acceleration = 0.0;     // e'' applied [m/s^2]
  bool velocity_clipped = false;  // the law asked for a velocity outside the bounds
};
AxisStep AdvanceAxis(ControllerKind kind, const AxisGains& gains, double period, double force_error, bool integrate,
                     double integral_limit, double velocity_min, double velocity_max, AxisLawState* state) noexcept;

}  // namespace internal

/// The one interface of the four laws (chosen by options.kind): the protections are
/// shared, the law differs (internal::AdvanceAxis). A plain value type, no virtual calls.
class ForceController {
 public:
  /// Validates the options (positive finite period, m > 0, b > 0, k >= 0, k_i >= 0, and for
  /// pos-adaptive k > 0 on force axes; limits ordered contact < soft < hard, ...) and,
  /// unless enforce_stability_bound is false, refuses gains whose discrete closed loop at
  /// the period T with the stated plant is unstable, giving the bound in the message.
  /// @throws InputError.
  explicit ForceController(const ControllerOptions& options);

  /// One control tick at time `now` [s] with the latest `reading` and the desired wrench
  /// (tool frame, compressive +z). Writes the command and returns its status.
  /// Allocation-free, never throws. A NaN, stale, or over-limit reading, or too long out of
  /// the force band, starts a latched retract within this tick.
  ControlStatus Step(double now, const ForceReading& reading, const Vector6d& desired_wrench,
                     ControlCommand* command) noexcept;
  /// The same with the reference's motion: it limits the approach (the tool's total speed
  /// toward the surface stays at or below approach_speed) and, with its height, holds the
  /// reference's height from first contact on (ControlCommand::offset then includes that
  /// lift along -z).
  ControlStatus Step(double now, const ForceReading& reading, const Vector6d& desired_wrench,
                     const ReferenceMotion& reference, ControlCommand* command) noexcept;

  /// Back to rest: zero offset, velocity and integral; clears a latched retract.
  void Reset() noexcept;

  [[nodiscard]] const ControllerOptions& options() const noexcept { return options_; }
  [[nodiscard]] ControllerKind kind() const noexcept { return options_.kind; }
  /// The integral term K_i * integral(F_d - F_e) per axis [N] (the adaptive compensation).
  [[nodiscard]] Vector6d IntegralForce() const noexcept;
  [[nodiscard]] const ControlCommand& last_command() const noexcept { return command_; }
  /// First contact was made (confirm_ticks readings in a row at or above the threshold).
  [[nodiscard]] bool contact_made() const noexcept { return contact_confirmed_; }
  /// The estimated environment stiffness along tool z [N/m] (stiffness_max before contact).
  [[nodiscard]] double stiffness_estimate() const noexcept { return stiffness_estimate_; }
  /// The sensor bias the tare measured (zero before the tare ends or without one).
  [[nodiscard]] const Vector6d& tare() const noexcept { return tare_; }
  /// The rate at which the reference is to advance next tick, relative to its plan, in
  /// [kMinFeedScale, 1]: 1 until the contact rise is over, then ContactOptions' feed the
  /// loop can follow. The caller (a replay, a closed loop) scales its clock by it.
  [[nodiscard]] double FeedScale() const noexcept { return feed_scale_; }
  /// The damping b on axis i this tick [N s/m].
  [[nodiscard]] double damping(int axis) const noexcept;

 private:
  void Retract(ControlStatus cause) noexcept;
  /// The fault this reading raises (NaN, stale, hard limit, out of band too long), or kFreeSpace.
  ControlStatus CheckReading(double now, const ForceReading& reading, const Vector6d& desired_wrench) noexcept;

  ControllerOptions options_;
  std::array<internal::AxisLawState, 6> axes_{};
  ControlCommand command_;
  bool retracting_ = false;
  ControlStatus retract_cause_ = ControlStatus::kFreeSpace;
  double retract_target_ = 0.0;
  bool contact_made_ = false;
  double out_of_band_since_ = -1.0;
  // Contact transition (ContactOptions).
  bool ContactActive() const noexcept { return options_.protection.enabled && options_.contact.enabled; }
  void UpdateTare(double now, const ForceReading& reading) noexcept;
  void UpdateStiffness(double offset, double force, double desired) noexcept;
  double start_time_ = std::numeric_limits<double>::quiet_NaN();
  bool tared_ = false;
  Vector6d tare_sum_ = Vector6d::Zero();
  int tare_count_ = 0;
  Vector6d tare_ = Vector6d::Zero();
  bool touching_ = false;  // this tick's reading is at or above the contact threshold on a force axis (CheckReading)
  int touching_run_ = 0;
  bool contact_confirmed_ = false;
  double contact_height_ = std::numeric_limits<double>::quiet_NaN();
  double lift_ = 0.0;           // [m] along -z: the reference held at its first-contact height
  double previous_depth_ = 0.0;     // [m] the last command's depth below the planned level
  bool rising_ = false;         // between first contact and the force's first reaching F_d - integral_zone
  double rise_origin_ = 0.0;    // offsets are summed relative to the first one [m]
  double rise_w_ = 0.0, rise_z_ = 0.0, rise_f_ = 0.0, rise_zz_ = 0.0, rise_zf_ = 0.0;
  double stiffness_estimate_ = 0.0;
  void UpdateFeedScale(const ReferenceMotion& reference) noexcept;
  double feed_scale_ = 1.0;
};

}  // namespace glide::control
