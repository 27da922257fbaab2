#include "control/controller.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "io/error.h"

namespace glide::control {
namespace {

Vector6d Press(double fz) {
  Vector6d w = Vector6d::Zero();
  w(2) = fz;
  return w;
}

ForceReading Reading(double fz, double stamp) { return {Press(fz), stamp}; }

// The law and its protections from the first tick, for tests that start in contact: the
// tare would take a press at start-up for the sensor's bias.
ControllerOptions Untared() {
  ControllerOptions options;
  options.contact.tare_time = 0.0;
  return options;
}

TEST(Controller, NamesRoundTrip) {
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kAdmittance,
                              ControllerKind::kPositionAdaptive, ControllerKind::kVelocityAdaptive}) {
    EXPECT_EQ(ParseControllerKind(ControllerName(kind)), kind);
  }
  EXPECT_THROW(ParseControllerKind("pid"), InputError);
}

TEST(Controller, PushesInBelowTheDesiredForceAndBacksOffAbove) {
  ForceController controller{Untared()};
  ControlCommand command;
  controller.Step(0.0, Reading(5.0, 0.0), Press(10.0), &command);
  EXPECT_GT(command.velocity(2), 0.0);  // +z is into the surface
  controller.Reset();
  controller.Step(0.0, Reading(15.0, 0.0), Press(10.0), &command);
  EXPECT_LT(command.velocity(2), 0.0);
  // Axes not under force control stay put whatever they read.
  EXPECT_EQ(command.offset(0), 0.0);
  EXPECT_EQ(command.offset(5), 0.0);
}

TEST(Controller, NaNReadingRetractsWithinOneTickAndLatches) {
  ForceController controller{Untared()};
  ControlCommand command;
  double t = 0.0;
  for (; t < 1.0; t += 0.008) controller.Step(t, Reading(10.0, t), Press(10.0), &command);
  const double before = command.offset(2);
  ForceReading bad = Reading(std::numeric_limits<double>::quiet_NaN(), t);
  EXPECT_EQ(controller.Step(t, bad, Press(10.0), &command), ControlStatus::kRetractNaN);
  EXPECT_LT(command.offset(2), before);
  EXPECT_LT(command.velocity(2), 0.0);
  // A good reading afterwards does not resume the press: the retract latches.
  const double retracting = command.offset(2);
  EXPECT_EQ(controller.Step(t + 0.008, Reading(10.0, t + 0.008), Press(10.0), &command), ControlStatus::kRetractNaN);
  EXPECT_LT(command.offset(2), retracting);
  EXPECT_TRUE(std::isfinite(command.offset(2)));
  controller.Reset();
  EXPECT_FALSE(IsRetract(controller.Step(0.0, Reading(10.0, 0.0), Press(10.0), &command)));
}

TEST(Controller, StaleReadingRetractsOnTheTickItTurnsStale) {
  ControllerOptions options;
  options.protection.max_reading_age = 0.02;
  ForceController controller{options};
  ControlCommand command;
  const ForceReading frozen = Reading(10.0, 0.0);
  EXPECT_FALSE(IsRetract(controller.Step(0.016, frozen, Press(10.0), &command)));  // 16 ms old: fine
  const double before = command.offset(2);
  EXPECT_EQ(controller.Step(0.024, frozen, Press(10.0), &command), ControlStatus::kRetractStale);  // 24 ms old
  EXPECT_LT(command.offset(2), before);
}

TEST(Controller, HardLimitRetractsAndSoftLimitHoldsMotionIntoTheSurface) {
  ForceController controller{Untared()};
  ControlCommand command;
  EXPECT_EQ(controller.Step(0.0, Reading(25.0, 0.0), Press(40.0), &command), ControlStatus::kSoftLimited);
  EXPECT_LE(command.velocity(2), 0.0);  // F_d = 40 N would push in; the soft limit (20 N) forbids it
  EXPECT_EQ(controller.Step(0.008, Reading(31.0, 0.008), Press(40.0), &command), ControlStatus::kRetractHardLimit);
  EXPECT_LT(command.velocity(2), 0.0);
}

TEST(Controller, RetractStopsAtTheRetractDistance) {
  ControllerOptions options;
  ForceController controller{options};
  ControlCommand command;
  controller.Step(0.0, Reading(std::numeric_limits<double>::infinity(), 0.0), Press(10.0), &command);
  for (int i = 1; i < 200; ++i) controller.Step(i * 0.008, Reading(0.0, i * 0.008), Press(10.0), &command);
  EXPECT_NEAR(command.offset(2), -options.protection.retract_distance, 1e-12);
  EXPECT_EQ(command.velocity(2), 0.0);
}

TEST(Controller, NoIntegralWindUpOutOfContact) {
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kPositionAdaptive,
                              ControllerKind::kVelocityAdaptive}) {
    ControllerOptions options;
    options.kind = kind;
    ForceController controller{options};
    ControlCommand command;
    // Ten seconds in free space (reading below the contact threshold, noise-like).
    for (int i = 0; i < 1250; ++i) {
      const double t = i * 0.008;
      const ControlStatus status = controller.Step(t, Reading(0.3 * std::sin(i), t), Press(10.0), &command);
      EXPECT_EQ(status, ControlStatus::kFreeSpace);
    }
    EXPECT_EQ(controller.IntegralForce()(2), 0.0) << ControllerName(kind);
    // It seeks the surface no faster than the approach speed.
    EXPECT_LE(command.velocity(2), options.protection.approach_speed + 1e-15);
  }
}

TEST(Controller, IntegralIsBoundedByTheIntegralLimit) {
  ControllerOptions options = Untared();
  options.protection.integral_zone = 1e9;
  options.protection.force_band = 1e9;
  ForceController controller{options};
  for (int i = 0; i < 5000; ++i) controller.Step(i * 0.008, Reading(2.0, i * 0.008), Press(10.0), nullptr);
  EXPECT_NEAR(controller.IntegralForce()(2), options.protection.integral_limit, 1e-9);
}

TEST(Controller, OutOfBandTooLongRetracts) {
  ControllerOptions options = Untared();
  ForceController controller{options};
  ControlCommand command;
  double t = 0.0;
  for (; t < 0.5; t += 0.008) controller.Step(t, Reading(10.0, t), Press(10.0), &command);
  // Contact lost (the tool slid off the edge): 0 N, 10 N below the desired force.
  ControlStatus status = ControlStatus::kInContact;
  const double lost = t;
  for (; t < lost + 1.0 && !IsRetract(status); t += 0.008) status = controller.Step(t, Reading(0.0, t), Press(10.0), &command);
  EXPECT_EQ(status, ControlStatus::kRetractOutOfBand);
  EXPECT_NEAR(t - lost, options.protection.max_out_of_band_time, 0.02);
}

TEST(Controller, BadOptionsAreRefusedNamingTheValue) {
  auto expect_refused = [](const ControllerOptions& options, const std::string& needle) {
    try {
      ForceController controller(options);
      ADD_FAILURE() << "expected InputError mentioning " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  ControllerOptions o;
  o.period = 0.0;
  expect_refused(o, "period");
  o = ControllerOptions{};
  o.period = -0.008;
  expect_refused(o, "period");
  o = ControllerOptions{};
  o.gains.m(2) = 0.0;
  expect_refused(o, "m[z]");
  o = ControllerOptions{};
  o.gains.b(1) = std::numeric_limits<double>::quiet_NaN();
  expect_refused(o, "b[y]");
  o = ControllerOptions{};
  o.kind = ControllerKind::kPositionAdaptive;
  o.gains.k(2) = 0.0;
  expect_refused(o, "k[z]");
  o = ControllerOptions{};
  o.protection.soft_force_limit = 40.0;
  expect_refused(o, "soft limit");
  o = ControllerOptions{};
  o.force_axes = {};
  expect_refused(o, "force_axes");
}

}  // namespace
}  // namespace glide::control
