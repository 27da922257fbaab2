#include "control/contact_simulation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <fmt/format.h>

#include "io/error.h"

namespace glide::control {

namespace {

void ValidateSimulation(const SimulationOptions& o) {
  const auto& e = o.environment;
  if (!std::isfinite(e.stiffness) || e.stiffness <= 0.0) {
    throw InputError(fmt::format("simulation: environment stiffness k_e = {} N/m must be > 0", e.stiffness));
  }
  if (!std::isfinite(e.friction) || e.friction < 0.0) {
    throw InputError(fmt::format("simulation: friction coefficient = {} must be >= 0", e.friction));
  }
  if (!std::isfinite(e.tool_radius) || e.tool_radius < 0.0) {
    throw InputError(fmt::format("simulation: tool radius = {} m must be >= 0", e.tool_radius));
  }
  if (!std::isfinite(o.robot.lag) || o.robot.lag < 0.0) {
    throw InputError(fmt::format("simulation: robot lag = {} s must be >= 0", o.robot.lag));
  }
  if (o.robot.delay_cycles < 0 || o.robot.delay_cycles > 100) {
    throw InputError(fmt::format("simulation: robot delay = {} cycles must be in [0, 100]", o.robot.delay_cycles));
  }
  if (!std::isfinite(o.sensor.noise_std) || o.sensor.noise_std < 0.0) {
    throw InputError(fmt::format("simulation: sensor noise = {} N must be >= 0", o.sensor.noise_std));
  }
  if (!o.sensor.bias.allFinite()) throw InputError("simulation: sensor bias must be finite");
  for (double p : {o.sensor.spike_probability, o.sensor.dropout_probability}) {
    if (!(p >= 0.0 && p <= 1.0)) throw InputError(fmt::format("simulation: fault probability {} must be in [0, 1]", p));
  }
  if (!std::isfinite(o.sensor.spike_magnitude)) throw InputError("simulation: spike magnitude must be finite");
}

// Tool frame: z along the pressing direction -n, x the base x axis made orthogonal to it
// (the base y axis when n is nearly along x).
Eigen::Matrix3d ToolRotation(const Eigen::Vector3d& outward_normal) {
  const Eigen::Vector3d z = -outward_normal;
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z.x() * z;
  if (x.norm() < 0.1) x = Eigen::Vector3d::UnitY() - z.y() * z;
  x.normalize();
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  return r;
}

}  // namespace

PlantModel PlantOf(const SimulationOptions& options) {
  PlantModel plant;
  plant.environment_stiffness = options.environment.stiffness;
  plant.robot_lag = options.robot.lag;
  plant.robot_delay_cycles = options.robot.delay_cycles;
  plant.stiffness_min = std::min(plant.stiffness_min, plant.environment_stiffness);
  plant.stiffness_max = std::max(plant.stiffness_max, plant.environment_stiffness);
  return plant;
}

ContactSimulation::ContactSimulation(const ContactSurface& surface, const ControllerOptions& controller,
                                     const SimulationOptions& options)
    : surface_(&surface), controller_(controller), options_(options), rng_(options.sensor.seed) {
  ValidateSimulation(options);
  lag_alpha_ = options.robot.lag > 0.0 ? std::exp(-controller.period / options.robot.lag) : 0.0;
  commands_.assign(static_cast<std::size_t>(options.robot.delay_cycles) + 1, Eigen::Vector3d::Zero());
}

void ContactSimulation::Reset(const Eigen::Vector3d& position) noexcept {
  controller_.Reset();
  std::fill(commands_.begin(), commands_.end(), position);
  head_ = 0;
  position_ = position;
  previous_position_ = position;
  t_ = 0.0;
  started_ = true;
  last_reading_ = ForceReading{};
  has_previous_reference_ = false;
  previous_height_ = std::numeric_limits<double>::quiet_NaN();
  rng_.seed(options_.sensor.seed);
  noise_.reset();
  uniform_.reset();
}

SimulationTick ContactSimulation::Step(const ToolReference& reference) noexcept {
  const double period = controller_.options().period;
  if (!started_) {
    Reset(reference.position);
    t_ = 0.0;
  }
  if (reference.normal.allFinite() && reference.normal.norm() > 1e-9) normal_ = reference.normal.normalized();

  // 1. The robot: toward the command of `delay` ticks before the latest one. The ring
  // buffer holds the last delay + 1 commands; head_ points at the oldest.
  const Eigen::Vector3d& target = commands_[head_];
  previous_position_ = position_;
  position_ = lag_alpha_ * position_ + (1.0 - lag_alpha_) * target;

  // 2. The environment at the true surface.
  const EnvironmentOptions& env = options_.environment;
  const SurfaceQuery surface = surface_->Query(position_);
  const double penetration =
      surface.found ? env.tool_radius - surface.signed_distance : std::numeric_limits<double>::quiet_NaN();
  double normal_force = 0.0;  // pushing the tool out along surface.normal [N]
  if (surface.found && (penetration > 0.0 || env.bonded)) normal_force = env.stiffness * penetration;
  Eigen::Vector3d f_on_tool = normal_force * surface.normal;
  if (env.friction > 0.0 && normal_force > 0.0) {
    const Eigen::Vector3d v = (position_ - previous_position_) / period;
    const Eigen::Vector3d v_t = v - v.dot(surface.normal) * surface.normal;
    const double speed = v_t.norm();
    if (speed > 1e-9) f_on_tool -= env.friction * normal_force * v_t / speed;
  }
  const Eigen::Matrix3d r_base_tool = ToolRotation(normal_);
  // The wrench the tool applies to the workpiece, in the tool frame (a press is +z).
  const Eigen::Vector3d f_tool = r_base_tool.transpose() * (-f_on_tool);

  // 3. The sensor.
  const SensorOptions& sensor = options_.sensor;
  const bool stale = sensor.stale_from && t_ >= *sensor.stale_from && t_ > 0.0;
  const bool dropped = sensor.dropout_probability > 0.0 && t_ > 0.0 && uniform_(rng_) < sensor.dropout_probability;
  if (!stale && !dropped) {
    ForceReading reading;
    for (int i = 0; i < 3; ++i) {
      reading.wrench(i) = f_tool(i) + sensor.bias(i) + sensor.noise_std * noise_(rng_);
    }
    for (int i = 3; i < 6; ++i) reading.wrench(i) = sensor.bias(i);  // a point contact has no torque
    reading.stamp = t_;
    if (sensor.spike_probability > 0.0 && uniform_(rng_) < sensor.spike_probability) {
      reading.wrench(2) += sensor.spike_magnitude;
    }
    if (sensor.nan_from && t_ >= *sensor.nan_from) reading.wrench.setConstant(std::numeric_limits<double>::quiet_NaN());
    last_reading_ = reading;
  }

  // 4. The controller and the new command.
  Vector6d desired = Vector6d::Zero();
  desired(2) = reference.desired_force;
  // The reference's own motion this tick, in the tool frame; along z from its planned
  // height where known (the descent toward the planned level, whatever the curvature).
  ReferenceMotion motion;
  motion.height = reference.height;
  if (has_previous_reference_) {
    motion.velocity.head<3>() = r_base_tool.transpose() * (reference.position - previous_reference_) / period;
    if (std::isfinite(reference.height) && std::isfinite(previous_height_)) {
      motion.velocity(2) = (previous_height_ - reference.height) / period;
    }
  }
  has_previous_reference_ = true;
  previous_reference_ = reference.position;
  previous_height_ = reference.height;
  ControlCommand command;
  const ControlStatus status = controller_.Step(t_, last_reading_, desired, motion, &command);
  const Eigen::Vector3d commanded = reference.position + r_base_tool * command.offset.head<3>();
  commands_[head_] = commanded;
  head_ = (head_ + 1) % commands_.size();

  SimulationTick tick;
  tick.t = t_;
  tick.position = position_;
  tick.commanded = commanded;
  tick.reference = reference.position;
  tick.f_true = f_tool(2);
  tick.f_measured = last_reading_.wrench(2);
  tick.f_desired = reference.desired_force;
  tick.penetration = penetration;
  tick.status = status;
  t_ += period;
  return tick;
}

void ValidateTrajectory(const std::vector<TrajectorySample>& trajectory, const std::string& what) {
  if (trajectory.size() < 2) {
    throw InputError(fmt::format("{}: needs at least two samples to replay, got {}", what, trajectory.size()));
  }
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    const TrajectorySample& s = trajectory[i];
    if (!std::isfinite(s.t) || !s.x.allFinite() || !s.n.allFinite()) {
      throw InputError(fmt::format("{}: sample {} (t = {}) has a non-finite time, position or normal", what, i, s.t));
    }
    if (s.n.norm() < 1e-9) throw InputError(fmt::format("{}: sample {} (t = {}) has a zero normal", what, i, s.t));
    if (i > 0 && !(s.t > trajectory[i - 1].t)) {
      throw InputError(fmt::format("{}: time must increase strictly, but sample {} has t = {} after t = {}", what, i,
                                   s.t, trajectory[i - 1].t));
    }
  }
}

void ValidateHold(double hold_s, const std::string& what) {
  if (!std::isfinite(hold_s) || hold_s < 0.0) {
    throw InputError(
        fmt::format("{} {}: expected a hold time >= 0 [s] (0 ends at the trajectory's last point)", what, hold_s));
  }
}

std::size_t HoldTicks(double hold_s, double period) {
  // 1e-9: a hold of a whole number of periods is that many ticks despite rounding.
  return static_cast<std::size_t>(std::ceil(hold_s / period - 1e-9));
}

std::size_t HoldAtEnd(ContactSimulation& simulation, const ToolReference& last, double hold_s,
                      std::vector<SimulationTick>& log) {
  ValidateHold(hold_s, "hold");
  const double period = simulation.period();
  const std::size_t ticks = HoldTicks(hold_s, period);
  log.reserve(log.size() + ticks);
  for (std::size_t n = 0; n < ticks; ++n) {
    SimulationTick tick = simulation.Step(last);
    if (!log.empty()) tick.t = log.back().t + period;
    log.push_back(tick);
  }
  return ticks;
}

std::vector<SimulationTick> ReplayTrajectory(const std::vector<TrajectorySample>& trajectory,
                                             const ContactSurface& surface, const ControllerOptions& controller,
                                             const SimulationOptions& options, double desired_force, double hold_s) {
  ValidateTrajectory(trajectory, "trajectory");
  if (!std::isfinite(desired_force)) throw InputError("replay: desired force must be finite");
  ValidateHold(hold_s, "replay: hold");
  ContactSimulation simulation(surface, controller, options);
  const double t0 = trajectory.front().t;
  const double t_end = trajectory.back().t;
  const double period = controller.period;
  // The trajectory's clock tau advances by T FeedScale() per tick (the feed the force loop
  // can follow): one tick per period while tau <= t_end.
  const auto planned_ticks = static_cast<std::size_t>(std::floor((t_end - t0) / period + 1e-9)) + 1;
  std::vector<SimulationTick> log;
  log.reserve(planned_ticks + HoldTicks(hold_s, period));
  std::size_t segment = 0;
  ToolReference reference;
  double tau = t0;
  for (std::size_t n = 0; tau <= t_end + 1e-9 * period; ++n) {
    while (segment + 2 < trajectory.size() && trajectory[segment + 1].t <= tau) ++segment;
    const TrajectorySample& a = trajectory[segment];
    const TrajectorySample& b = trajectory[segment + 1];
    const double s = std::clamp((tau - a.t) / (b.t - a.t), 0.0, 1.0);
    reference.position = (1.0 - s) * a.x + s * b.x;
    reference.normal = ((1.0 - s) * a.n.normalized() + s * b.n.normalized());
    if (reference.normal.norm() < 1e-9) reference.normal = b.n;
    reference.normal.normalize();
    reference.desired_force = desired_force;
    reference.height = (1.0 - s) * a.gamma + s * b.gamma - options.environment.tool_radius;
    SimulationTick tick = simulation.Step(reference);
    tick.t = t0 + static_cast<double>(n) * period;
    log.push_back(tick);
    tau += period * simulation.controller().FeedScale();
  }
  // The trajectory's last point: the last sample itself (the resampled ticks stop within a
  // period of it).
  reference.position = trajectory.back().x;
  reference.normal = trajectory.back().n.normalized();
  reference.height = trajectory.back().gamma - options.environment.tool_radius;
  HoldAtEnd(simulation, reference, hold_s, log);
  return log;
}

}  // namespace glide::control
