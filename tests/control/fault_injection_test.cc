// Fault injection in the simulated contact: every fault either keeps the true force in the
// band or ends in a safe retract, as documented in docs/method.md section 3, and the true
// force never exceeds the hard limit.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "control/contact_simulation.h"
#include "control/contact_surface.h"
#include "control/controller.h"

namespace glide::control {
namespace {

enum class Outcome { kHeld, kRetracted };

struct Fault {
  std::string name;
  double surface_z = 0.0;          // where the surface really is; the plan believes z = 0 [m]
  double stiffness_factor = 1.0;   // true k_e / configured k_e
  SensorOptions sensor;
  RobotOptions robot;
  Outcome expected = Outcome::kHeld;
};

struct PressRun {
  double max_true_force = 0.0;
  double max_band_error_late = 0.0;  // |f - F_d| over the last second
  bool retracted = false;
  double final_force = 0.0;
};

// Presses 10 N while sliding 5 cm/s along x over a plane the plan believes at z = 0 for 4 s
// at T = 8 ms: the reference descends from 2 cm above it at 2 cm/s to 1 mm above it and
// stays there, its planned height going to the controller (the contact transition).
PressRun Press(const Fault& fault) {
  ControllerOptions controller;
  SimulationOptions options;
  options.sensor = fault.sensor;
  options.robot = fault.robot;
  options.environment.stiffness = 5000.0 * fault.stiffness_factor;
  controller.plant.environment_stiffness = 5000.0;  // what the cell was configured for
  controller.plant.robot_lag = 0.0;
  controller.plant.robot_delay_cycles = 0;
  PlaneSurface plane({0.0, 0.0, fault.surface_z}, {0.0, 0.0, 1.0});
  ContactSimulation simulation(plane, controller, options);
  PressRun run;
  const int ticks = static_cast<int>(4.0 / controller.period);
  for (int n = 0; n < ticks; ++n) {
    const double t = n * controller.period;
    ToolReference reference;
    reference.position = {0.05 * t, 0.0, std::max(0.001, 0.02 - 0.02 * t)};
    reference.normal = Eigen::Vector3d::UnitZ();
    reference.desired_force = 10.0;
    reference.height = reference.position.z();
    const SimulationTick tick = simulation.Step(reference);
    run.max_true_force = std::max(run.max_true_force, tick.f_true);
    if (IsRetract(tick.status)) run.retracted = true;
    if (tick.t >= 3.0) run.max_band_error_late = std::max(run.max_band_error_late, std::abs(tick.f_true - 10.0));
    run.final_force = tick.f_true;
  }
  return run;
}

std::vector<Fault> Faults() {
  std::vector<Fault> faults;
  auto add = [&](Fault f) { faults.push_back(std::move(f)); };
  Fault f;
  f.sensor.noise_std = 0.3;
  {
    Fault g = f;
    g.name = "nan_reading";
    g.sensor.nan_from = 2.0;
    g.expected = Outcome::kRetracted;
    add(g);
  }
  {
    Fault g = f;
    g.name = "stale_reading";
    g.sensor.stale_from = 2.0;
    g.expected = Outcome::kRetracted;
    add(g);
  }
  {
    Fault g = f;
    g.name = "spikes_of_40N";
    g.sensor.spike_probability = 0.01;
    g.sensor.spike_magnitude = 40.0;  // a reading above the hard limit: retract
    g.expected = Outcome::kRetracted;
    add(g);
  }
  {
    Fault g = f;
    g.name = "spikes_of_3N";
    g.sensor.spike_probability = 0.02;
    g.sensor.spike_magnitude = 3.0;
    add(g);
  }
  {
    Fault g = f;
    g.name = "rare_dropouts";
    g.sensor.dropout_probability = 0.05;  // lost samples come alone or in pairs: at most 16-24 ms old, not stale
    add(g);
  }
  {
    Fault g = f;
    g.name = "frequent_dropouts";
    g.sensor.dropout_probability = 0.5;  // runs of 4 lost samples (32 ms > the 25 ms age limit) come soon: stale
    g.expected = Outcome::kRetracted;
    add(g);
  }
  for (double dz : {-0.005, 0.005}) {
    Fault g = f;
    g.name = dz > 0 ? "surface_5mm_higher" : "surface_5mm_lower";
    g.surface_z = dz;
    add(g);
  }
  for (double factor : {0.2, 0.5, 2.0, 5.0}) {
    Fault g = f;
    g.name = "stiffness_x" + std::to_string(static_cast<int>(factor * 10)) + "_tenths";
    g.stiffness_factor = factor;
    add(g);
  }
  {
    Fault g = f;
    g.name = "robot_lags_3_cycles";
    g.robot.delay_cycles = 3;
    g.robot.lag = 0.01;
    add(g);
  }
  return faults;
}

class FaultInjection : public ::testing::TestWithParam<Fault> {};

TEST_P(FaultInjection, HoldsTheBandOrRetractsAndNeverExceedsTheHardLimit) {
  const Fault& fault = GetParam();
  const PressRun run = Press(fault);
  EXPECT_LE(run.max_true_force, 30.0) << fault.name;
  if (fault.expected == Outcome::kRetracted) {
    EXPECT_TRUE(run.retracted) << fault.name;
    EXPECT_EQ(run.final_force, 0.0) << fault.name << ": the tool must have left the surface";
  } else {
    EXPECT_FALSE(run.retracted) << fault.name;
    EXPECT_LE(run.max_band_error_late, 1.5) << fault.name;
  }
}

INSTANTIATE_TEST_SUITE_P(Faults, FaultInjection, ::testing::ValuesIn(Faults()),
                         [](const ::testing::TestParamInfo<Fault>& param) { return param.param.name; });

}  // namespace
}  // namespace glide::control
