#pragma once
// A simulated polishing contact to run the force controllers on (docs/method.md, section 3).
//
// Every tick (period T = the controller's period):
//   1. the robot moves toward the pose commanded d ticks ago, exactly or through a
//      first-order lag (exact discretisation: p <- a p + (1 - a) c, a = exp(-T / lag));
//   2. the environment pushes back with k_e * penetration along the contact normal, where
//      penetration = tool radius - signed distance of the tool centre to the TRUE surface
//      (ContactSurface: a mesh through Embree, or an analytic plane/sphere), 0 out of
//      contact unless the spring is bonded (two-sided, for the linear analysis), plus
//      optional Coulomb friction against the sliding direction;
//   3. the force sensor reads that wrench in the tool frame with Gaussian noise and a bias;
//   4. the controller steps on the reading and the command X_c = X_d + R_base_tool * e is
//      stored for the robot.
// The simulation knows the true force: metrics use it, the measured one is logged beside.
//
// Step() is the per-tick API a closed loop drives (the planner re-evaluated at the returned
// tool position every tick); ReplayTrajectory() replays a planned trajectory. Both end with
// HoldAtEnd(): the press kept at the trajectory's last point for a hold time.

#include <cstdint>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "control/contact_surface.h"
#include "control/controller.h"
#include "io/geometry.h"

namespace glide::control {

struct EnvironmentOptions {
  double stiffness = 5000.0;  // k_e [N/m] (a compliant polishing pad)
  double friction = 0.0;      // Coulomb coefficient mu (0 = none)
  bool bonded = false;        // true: the spring also pulls (tension), so the loop stays linear
  double tool_radius = 0.0;   // [m] ball tool; 0 = point contact
};

struct RobotOptions {
  double lag = 0.0;      // first-order time constant of the robot's position loop [s]; 0 = perfect
  int delay_cycles = 0;  // dead time in control periods
};

struct SensorOptions {
  double noise_std = 0.3;               // Gaussian noise per force component [N]
  Vector6d bias = Vector6d::Zero();     // constant offset of the reading [N | N m]
  std::uint64_t seed = 1;
  // Fault injection (tests, demonstrations): from these times [s] on, the reading is NaN,
  // or the sensor stops updating (the reading and its stamp freeze).
  std::optional<double> nan_from;
  std::optional<double> stale_from;
  // Random faults per sample (0 = never; the noise sequence is unchanged when both are 0):
  double spike_probability = 0.0;    // a reading gets spike_magnitude added along tool z
  double spike_magnitude = 0.0;      // [N]
  double dropout_probability = 0.0;  // a sample is lost: the reading and its stamp stay the previous ones
};

struct SimulationOptions {
  EnvironmentOptions environment;
  RobotOptions robot;
  SensorOptions sensor;
};

/// What the planner asks for this tick.
struct ToolReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // X_d: reference tool centre, base frame [m]
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // outward surface normal (unit); tool z = -normal
  double desired_force = 10.0;                          // F_d, compressive along tool z [N]
  /// The planned height of X_d above the contact level, Gamma(X_d) - r_tool [m]; NaN if
  /// unknown. The controller holds the reference at its height of first contact
  /// (ContactOptions) and counts the reference's descent against its approach speed.
  double height = std::numeric_limits<double>::quiet_NaN();
};

/// The state after one tick.
struct SimulationTick {
  double t = 0.0;                                         // [s]
  Eigen::Vector3d position = Eigen::Vector3d::Zero();     // actual tool centre, base frame [m]
  Eigen::Vector3d commanded = Eigen::Vector3d::Zero();    // X_c sent this tick [m]
  Eigen::Vector3d reference = Eigen::Vector3d::Zero();    // X_d [m]
  double f_true = 0.0;       // true contact force along the tool z axis, compressive [N]
  double f_measured = 0.0;   // what the sensor read along tool z [N]
  double f_desired = 0.0;    // [N]
  double penetration = 0.0;  // into the true surface [m]; < 0: clearance; NaN: no surface within reach
  ControlStatus status = ControlStatus::kFreeSpace;
};

/// The plant options the controller's stability check should assume for this simulation:
/// its stiffness as the nominal one, the default range widened to include it, its robot.
PlantModel PlantOf(const SimulationOptions& options);

class ContactSimulation {
 public:
  /// `surface` must outlive the simulation. Builds (and so validates) the controller.
  /// @throws InputError on bad options, including gains outside the stability bound.
  ContactSimulation(const ContactSurface& surface, const ControllerOptions& controller,
                    const SimulationOptions& options);

  /// Puts the robot at rest at `position`, clears the controller and the clock.
  void Reset(const Eigen::Vector3d& position) noexcept;

  /// Advances one period T. On the first call after construction the robot starts at the
  /// reference position. Allocation-free, never throws; a non-finite or zero reference
  /// normal keeps the previous one.
  SimulationTick Step(const ToolReference& reference) noexcept;

  [[nodiscard]] double time() const noexcept { return t_; }
  [[nodiscard]] double period() const noexcept { return controller_.options().period; }
  [[nodiscard]] const ForceController& controller() const noexcept { return controller_; }

 private:
  const ContactSurface* surface_;
  ForceController controller_;
  SimulationOptions options_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
  double lag_alpha_ = 0.0;
  std::vector<Eigen::Vector3d> commands_;  // ring buffer of the last delay + 1 commands
  std::size_t head_ = 0;
  bool started_ = false;
  double t_ = 0.0;
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d previous_position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_ = Eigen::Vector3d::UnitZ();
  ForceReading last_reading_;
  bool has_previous_reference_ = false;
  Eigen::Vector3d previous_reference_ = Eigen::Vector3d::Zero();
  double previous_height_ = std::numeric_limits<double>::quiet_NaN();
};

/// Checks a trajectory for replay: at least two samples, finite values, strictly increasing
/// t, non-zero normals. `what` names it. @throws InputError naming the first bad row.
void ValidateTrajectory(const std::vector<TrajectorySample>& trajectory, const std::string& what);

/// How long a force-controlled run keeps pressing at its trajectory's last point before it
/// ends [s], so the force has a steady state to measure (the paper's Figure 9 holds the
/// press at the target). `glide control --hold` and `glide run --hold` default to it.
inline constexpr double kDefaultHoldS = 2.0;

/// Checks a hold duration: finite and >= 0 [s]. `what` names it in the message (e.g.
/// "--hold"). @throws InputError.
void ValidateHold(double hold_s, const std::string& what);

/// The ticks a hold of `hold_s` [s] takes at `period` [s]: ceil(hold / T) (a hold shorter
/// than a period is one tick; 0 s is none). Expects a validated hold and period > 0.
std::size_t HoldTicks(double hold_s, double period);

/// The hold at the end of a trajectory, shared by the replay and the closed loop: steps
/// `simulation` HoldTicks(hold_s, T) times with `last` (the trajectory's last reference:
/// position, normal and desired force unchanged) and appends the ticks to `log`, their
/// times continuing its clock (log.back().t + T, ...). The controller keeps running (a
/// retract during the hold plays out like any other). Returns the number appended.
/// @throws InputError on a bad hold (ValidateHold, named "hold").
std::size_t HoldAtEnd(ContactSimulation& simulation, const ToolReference& last, double hold_s,
                      std::vector<SimulationTick>& log);

/// Replays `trajectory` (resampled by linear interpolation of position and normal) with a
/// constant desired force, then holds at its last point for `hold_s` [s] (HoldAtEnd). Each
/// tick advances the trajectory's clock by T times the controller's FeedScale() (1 until
/// the contact rise is over, then the feed the force loop can follow). Returns one tick per
/// period until that clock has passed the last sample's time, then HoldTicks(hold_s, T) more. @throws InputError (ValidateTrajectory, options,
/// hold).
std::vector<SimulationTick> ReplayTrajectory(const std::vector<TrajectorySample>& trajectory,
                                             const ContactSurface& surface, const ControllerOptions& controller,
                                             const SimulationOptions& options, double desired_force, double hold_s);

}  // namespace glide::control
