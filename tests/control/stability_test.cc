#include "control/stability.h"

#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "io/error.h"

namespace glide::control {
namespace {

// Largest real part of the roots of m s^3 + b s^2 + (k + ke) s + ki ke (companion matrix).
double MaxRealPart(double m, double b, double k, double ke, double ki) {
  Eigen::Matrix3d companion = Eigen::Matrix3d::Zero();
  companion(0, 0) = -b / m;
  companion(0, 1) = -(k + ke) / m;
  companion(0, 2) = -ki * ke / m;
  companion(1, 0) = 1.0;
  companion(2, 1) = 1.0;
  return companion.eigenvalues().real().maxCoeff();
}

TEST(Stability, ContinuousBoundIsWhereTheCubicCrossesTheImaginaryAxis) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> log_uniform(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double m = 8.0 * std::pow(10.0, log_uniform(rng));
    const double b = 300.0 * std::pow(10.0, log_uniform(rng));
    const double k = 250.0 * std::pow(10.0, log_uniform(rng));
    const double ke = 5000.0 * std::pow(10.0, log_uniform(rng));
    const double bound = ContinuousKiBound(ControllerKind::kIntegralAdaptiveAdmittance, m, b, k, ke);
    EXPECT_DOUBLE_EQ(bound, b * (k + ke) / (m * ke));
    EXPECT_LT(MaxRealPart(m, b, k, ke, 0.99 * bound), 0.0) << trial;
    EXPECT_GT(MaxRealPart(m, b, k, ke, 1.01 * bound), 0.0) << trial;
    // Eq. 29: for a rigid environment the bound tends to b / m.
    EXPECT_NEAR(ContinuousKiBound(ControllerKind::kIntegralAdaptiveAdmittance, m, b, k, 1e9 * ke), b / m, 1e-6 * b / m);
  }
}

TEST(Stability, DiscreteRadiusCrossesOneAtTheDiscreteBound) {
  const internal::AxisGains gains{8.0, 320.0, 250.0, 0.0};
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kPositionAdaptive,
                              ControllerKind::kVelocityAdaptive}) {
    for (const PlantModel plant : {PlantModel{5000.0, 0.0, 0}, PlantModel{5000.0, 0.01, 2}, PlantModel{20000.0, 0.0, 1}}) {
      const double bound = DiscreteKiBound(kind, gains, 0.008, plant);
      ASSERT_GT(bound, 0.0);
      internal::AxisGains g = gains;
      g.ki = 0.999 * bound;
      EXPECT_LT(DiscreteSpectralRadius(kind, g, 0.008, plant), 1.0) << ControllerName(kind);
      g.ki = 1.001 * bound;
      EXPECT_GT(DiscreteSpectralRadius(kind, g, 0.008, plant), 1.0) << ControllerName(kind);
    }
  }
}

TEST(Stability, DiscreteBoundTendsToTheRouthBoundAsThePeriodShrinks) {
  const internal::AxisGains gains{8.0, 320.0, 250.0, 0.0};
  const PlantModel plant;
  const double routh = ContinuousKiBound(ControllerKind::kIntegralAdaptiveAdmittance, 8.0, 320.0, 250.0, 5000.0);
  double previous_gap = 1e9;
  for (double period : {0.004, 0.001, 0.00025}) {
    const double gap = std::abs(DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, period, plant) - routh);
    EXPECT_LT(gap, previous_gap) << period;
    previous_gap = gap;
  }
  EXPECT_LT(previous_gap, 0.02 * routh);
}

TEST(Stability, DiscreteBoundsHaveTheirClosedFormsWithPerfectTracking) {
  // Found by this analysis and checked here over seeded random gains: the loop of Eq. 20-21
  // is stable up to k_i = Routh / (1 - bT/m); the pos-adaptive form (integral one tick late)
  // exactly up to the Routh bound.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int checked = 0;
  for (int i = 0; i < 100; ++i) {
    const double m = 8.0 * std::pow(10.0, 0.5 * u(rng)), b = 320.0 * std::pow(10.0, 0.5 * u(rng));
    const double k = 250.0 * std::pow(10.0, u(rng)), ke = 5000.0 * std::pow(10.0, 0.5 * u(rng));
    const double period = 0.004 * std::pow(10.0, 0.3 * u(rng));
    if (b * period / m >= 0.9) continue;
    const internal::AxisGains gains{m, b, k, 0.0};
    PlantModel plant;
    plant.environment_stiffness = ke;
    const double iaac = DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, period, plant);
    if (iaac == 0.0) continue;  // inner loop unstable at this period
    const double routh = ContinuousKiBound(ControllerKind::kIntegralAdaptiveAdmittance, m, b, k, ke);
    EXPECT_NEAR(iaac, routh / (1.0 - b * period / m), 1e-6 * iaac) << i;
    EXPECT_NEAR(DiscreteKiBound(ControllerKind::kPositionAdaptive, gains, period, plant), routh, 1e-6 * routh) << i;
    ++checked;
  }
  EXPECT_GT(checked, 30);
}

TEST(Stability, DelayAndLagTightenTheDiscreteBound) {
  const internal::AxisGains gains{8.0, 320.0, 250.0, 0.0};
  const double perfect = DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, PlantModel{});
  const double delayed =
      DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, PlantModel{5000.0, 0.0, 2});
  const double lagged =
      DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, PlantModel{5000.0, 0.02, 2});
  EXPECT_LT(delayed, perfect);
  EXPECT_LT(lagged, delayed);
}

TEST(Stability, UnstableInnerLoopHasNoStableIntegralGain) {
  // A mass so light that e'' = -(k + ke)/m e explodes at T = 8 ms.
  const internal::AxisGains gains{0.05, 1.0, 0.0, 0.0};
  EXPECT_GT(DiscreteSpectralRadius(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, PlantModel{}), 1.0);
  EXPECT_EQ(DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, PlantModel{}), 0.0);
}

TEST(Stability, ControllerRefusesGainsOutsideTheBoundNamingIt) {
  // The paper's fixed law (no contact schedule): the bound at the one stiffness assumed.
  ControllerOptions options;
  options.contact.enabled = false;
  options.gains.ki(2) = 1000.0;
  try {
    ForceController controller(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("k_i < "), std::string::npos) << message;
    EXPECT_NE(message.find("Eq. 28"), std::string::npos) << message;
    EXPECT_NE(message.find("40.4"), std::string::npos) << message;  // the Routh bound 320 * 5050 / (8 * 5000)
  }
  options.enforce_stability_bound = false;
  EXPECT_NO_THROW(ForceController{options});
}

TEST(Stability, ControllerRefusesARangeItsScheduledDampingCannotHoldNamingWhere) {
  // With the contact schedule the check covers the stiffness range; at T = 8 ms a light
  // virtual mass cannot hold the stiff end (the velocity mode bT/m passes 2).
  ControllerOptions options;
  options.gains.m(2) = 1.0;
  try {
    ForceController controller(options);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("cannot hold the stiffness range [1000, 50000] N/m"), std::string::npos) << message;
    EXPECT_NE(message.find("at k_e = "), std::string::npos) << message;
    EXPECT_NE(message.find("shorten T"), std::string::npos) << message;
  }
  // The same gains at T = 2 ms hold it.
  options.period = 0.002;
  EXPECT_NO_THROW(ForceController{options});
}

TEST(Stability, DefaultGainsAreInsideBothBoundsWithMargin) {
  const ControllerOptions options;
  const StabilityReport report = AnalyzeStability(options);
  EXPECT_TRUE(report.stable);
  EXPECT_LT(options.gains.ki(2), 0.25 * report.continuous_bound_ki);
  EXPECT_LT(options.gains.ki(2), 0.25 * report.discrete_bound_ki);
  // Still stable with a UR-like robot: two cycles of dead time and a 10 ms lag.
  ControllerOptions robot = options;
  robot.plant.robot_delay_cycles = 2;
  robot.plant.robot_lag = 0.01;
  EXPECT_TRUE(AnalyzeStability(robot).stable);
}

TEST(Stability, BadPlantIsRefused) {
  EXPECT_THROW(ValidatePlant(PlantModel{0.0, 0.0, 0}), InputError);
  EXPECT_THROW(ValidatePlant(PlantModel{5000.0, -1.0, 0}), InputError);
  EXPECT_THROW(ValidatePlant(PlantModel{5000.0, 0.0, -1}), InputError);
}

}  // namespace
}  // namespace glide::control
