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
  Vector6d b = Vector6d::Constant(320.0);   // damping [N s/m | N m s/rad]
  Vector6d k = Vector6d::Constant(250.0);   // stiffness [N/m | N m/rad]
  Vector6d ki = Vector6d::Constant(5.0);    // integral gain on the force error [1/s]
};

/// The default gains, chosen for k_e = 5000 N/m at T = 8 ms (docs/method.md, section 3).
AdmittanceGains DefaultGains();

/// The loop the stability check assumes: environment and robot (the paper's Assumption 1
/// and 3, plus the robot's lag and dead time which the paper leaves out).
struct PlantModel {
  double environment_stiffness = 5000.0;  // k_e [N/m] (also used for rotational force axes [N m/rad])
  double robot_lag = 0.0;                 // first-order time constant of the position loop [s]; 0 = perfect
  int robot_delay_cycles = 0;             // dead time of the robot in control periods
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
  double approach_speed = 0.01;        // [m/s] limit of e' toward the desired force while not in contact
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

  /// Back to rest: zero offset, velocity and integral; clears a latched retract.
  void Reset() noexcept;

  [[nodiscard]] const ControllerOptions& options() const noexcept { return options_; }
  [[nodiscard]] ControllerKind kind() const noexcept { return options_.kind; }
  /// The integral term K_i * integral(F_d - F_e) per axis [N] (the adaptive compensation).
  [[nodiscard]] Vector6d IntegralForce() const noexcept;
  [[nodiscard]] const ControlCommand& last_command() const noexcept { return command_; }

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
};

}  // namespace glide::control
