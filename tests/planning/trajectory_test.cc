// Trajectory integration on analytic fields: convergence from random starts without
// penetration, contact keeping, the integrator's measured error, stop reasons, bad input.

#include "planning/trajectory.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/error.h"
#include "tests/planning/analytic_fields.h"

namespace glide {
namespace {

using test::PlaneField;
using test::SphereField;
using test::WavyField;
using ::testing::HasSubstr;

struct ContactStats {
  double min_offset = 1e9;          // min over all samples of Gamma - tool_radius [m]
  double max_offset_after = -1e9;   // max |Gamma - tool_radius| after the first contact [m]
};

template <class Field>
ContactStats Stats(const Field& field, const PlannedTrajectory& traj, double tool_radius) {
  ContactStats s;
  for (std::size_t i = 0; i < traj.samples.size(); ++i) {
    // Recompute Gamma from the field: the recorded value must agree with it.
    const double gamma = field.Evaluate(traj.samples[i].x).gamma;
    EXPECT_NEAR(gamma, traj.samples[i].gamma, 1e-15);
    s.min_offset = std::min(s.min_offset, gamma - tool_radius);
    if (traj.first_contact >= 0 && static_cast<int>(i) >= traj.first_contact) {
      s.max_offset_after = std::max(s.max_offset_after, std::abs(gamma - tool_radius));
    }
  }
  return s;
}

TEST(Trajectory, PaperLikeRunApproachesContactsSlidesAndStops) {
  // The paper's geometry over a wavy sheet through the target: x0 5.5 cm above, x* 14 cm away.
  WavyField field;
  field.z0 = 0.315;
  field.amplitude = 0.008;
  const Eigen::Vector3d x0(0.356, -0.100, 0.37);
  const Eigen::Vector3d x_star(0.356, 0.040, 0.315);
  const Lmds lmds(field, x_star);
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, x0);
  ASSERT_TRUE(traj.reached) << StopReasonName(traj.stop);
  EXPECT_LE(traj.final_error_m, IntegrationOptions{}.convergence_tolerance);
  EXPECT_EQ(traj.steps + 1, static_cast<int>(traj.samples.size()));
  EXPECT_NEAR(traj.duration_s, traj.steps * 1e-3, 1e-9);
  ASSERT_GE(traj.first_contact, 0);
  const ContactStats s = Stats(field, traj, 0.0);
  EXPECT_GT(s.min_offset, -1e-4);          // never penetrates
  EXPECT_LT(s.max_offset_after, 1.5e-3);   // stays within 1.5 mm once in contact
  // Contact comes before the end, and the tool slides a good part of the way in contact.
  const double contact_y = traj.samples[static_cast<std::size_t>(traj.first_contact)].x.y();
  EXPECT_LT(contact_y, 0.0);
  // The path is longer than the straight line but not wandering.
  const double straight = (lmds.target() - x0).norm();
  EXPECT_GT(traj.path_length_m, straight);
  EXPECT_LT(traj.path_length_m, 1.6 * straight);
  std::printf("[ measured ] wavy paper-like run: %d steps, %.3f s, path %.4f m, final error %.2e m, "
              "min Gamma %.2e m, max |Gamma| after contact %.2e m\n",
              traj.steps, traj.duration_s, traj.path_length_m, traj.final_error_m, s.min_offset, s.max_offset_after);
}

TEST(Trajectory, HundredRandomStartsConvergeWithoutPenetration) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> height(0.002, 0.1);
  const SphereField sphere{Eigen::Vector3d(0.3, 0.0, 0.1), 0.12, std::nullopt};
  WavyField wavy;
  int converged = 0;
  double worst_penetration = 0.0, worst_error = 0.0, worst_contact_offset = 0.0;
  for (int i = 0; i < 100; ++i) {
    LmdsOptions options;
    options.tool_radius = i % 4 == 0 ? 0.005 : 0.0;
    PlannedTrajectory traj;
    ContactStats s;
    if (i % 2 == 0) {
      // Sphere: target on the upper half, start anywhere above the upper half.
      const Eigen::Vector3d t_dir(u(rng), u(rng), 1.0 + std::abs(u(rng)));
      const Eigen::Vector3d s_dir(u(rng), u(rng), 0.3 + std::abs(u(rng)));
      const Lmds lmds(sphere, sphere.center + (sphere.radius + options.tool_radius) * t_dir.normalized(), options);
      traj = IntegrateTrajectory(lmds, sphere.center + (sphere.radius + options.tool_radius + height(rng)) *
                                                           s_dir.normalized());
      s = Stats(sphere, traj, options.tool_radius);
    } else {
      const double tx = 0.1 * u(rng), ty = 0.1 * u(rng), sx = 0.15 * u(rng), sy = 0.15 * u(rng);
      const Lmds lmds(wavy, Eigen::Vector3d(tx, ty, wavy.Height(tx, ty) + options.tool_radius), options);
      traj = IntegrateTrajectory(
          lmds, Eigen::Vector3d(sx, sy, wavy.Height(sx, sy) + options.tool_radius + height(rng)));
      s = Stats(wavy, traj, options.tool_radius);
    }
    EXPECT_TRUE(traj.reached) << "start #" << i << " stopped: " << StopReasonName(traj.stop);
    converged += traj.reached ? 1 : 0;
    EXPECT_GT(s.min_offset, -1e-4) << "start #" << i << " penetrated";
    EXPECT_LT(s.max_offset_after, 1.5e-3) << "start #" << i;
    worst_penetration = std::min(worst_penetration, s.min_offset);
    worst_error = std::max(worst_error, traj.final_error_m);
    worst_contact_offset = std::max(worst_contact_offset, s.max_offset_after);
  }
  EXPECT_EQ(converged, 100);
  std::printf("[ measured ] 100 random starts: %d converged, worst final error %.2e m, deepest %.2e m, "
              "max |Gamma - r| after contact %.2e m\n",
              converged, worst_error, worst_penetration, worst_contact_offset);
}

TEST(Trajectory, Rk4ErrorAgainstAFinerStepIsMeasuredAndSmall) {
  WavyField field;
  field.z0 = 0.315;
  // The integrator's order on the paper's smooth system: the landing cap is only continuous.
  LmdsOptions smooth;
  smooth.landing_speed = 0.0;
  smooth.feed = 0.0;
  const Lmds lmds(field, Eigen::Vector3d(0.356, 0.040, 0.315), smooth);
  const Eigen::Vector3d x0(0.356, -0.100, 0.37);
  const auto run = [&](double dt, Integrator integrator) {
    IntegrationOptions o;
    o.time_step = dt;
    o.integrator = integrator;
    o.max_steps = static_cast<int>(std::lround(0.6 / dt));  // the approach and the first slide
    return IntegrateTrajectory(lmds, x0, o);
  };
  const PlannedTrajectory reference = run(1e-3 / 32, Integrator::kRk4);
  const auto max_error = [&](const PlannedTrajectory& traj, int stride) {
    double worst = 0.0;
    for (std::size_t k = 0; k < traj.samples.size(); ++k) {
      const std::size_t j = k * static_cast<std::size_t>(stride);
      if (j >= reference.samples.size()) break;
      worst = std::max(worst, (traj.samples[k].x - reference.samples[j].x).norm());
    }
    return worst;
  };
  const double rk4_1ms = max_error(run(1e-3, Integrator::kRk4), 32);
  const double rk4_2ms = max_error(run(2e-3, Integrator::kRk4), 64);
  const double euler_1ms = max_error(run(1e-3, Integrator::kEuler), 32);
  std::printf("[ measured ] max position error vs dt = 1/32 ms over 0.6 s: RK4 1 ms %.2e m, RK4 2 ms %.2e m, "
              "Euler 1 ms %.2e m\n",
              rk4_1ms, rk4_2ms, euler_1ms);
  EXPECT_LT(rk4_1ms, 1e-6);          // a micrometre: far below the 1 mm tolerances
  EXPECT_LT(rk4_1ms, 0.01 * euler_1ms);
  // Fourth order: halving the step divides the error by about 16 (measured 16.2).
  EXPECT_GT(rk4_2ms / std::max(rk4_1ms, 1e-300), 10.0);
}

TEST(Trajectory, StartStraightAboveTheTargetIsNotFrozen) {
  const PlaneField plane;
  const Lmds lmds(plane, Eigen::Vector3d(0.1, 0.2, 0.0));
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, Eigen::Vector3d(0.1, 0.2, 0.05));
  ASSERT_TRUE(traj.reached);
  for (const TrajectorySample& s : traj.samples) {
    EXPECT_NEAR(s.x.x(), 0.1, 1e-12);  // straight down, no sideways chatter
    EXPECT_NEAR(s.x.y(), 0.2, 1e-12);
    EXPECT_GT(s.x.z(), -1e-6);
  }
}

TEST(Trajectory, ToolCentreFollowsTheOffsetLevelSet) {
  const SphereField sphere{Eigen::Vector3d(0.0, 0.0, 0.0), 0.1, std::nullopt};
  LmdsOptions options;
  options.tool_radius = 0.01;
  const Lmds lmds(sphere, Eigen::Vector3d(0.0, 0.11, 0.0), options);
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, Eigen::Vector3d(0.0, -0.02, 0.16));
  ASSERT_TRUE(traj.reached);
  const ContactStats s = Stats(sphere, traj, options.tool_radius);
  EXPECT_GT(s.min_offset, -1e-4);
  EXPECT_LT(s.max_offset_after, 1e-3);
  EXPECT_NEAR(traj.samples.back().x.norm(), 0.11, 2e-4);
}

TEST(Trajectory, StopsWhereTheTrustedRegionEnds) {
  // Trusted only for x < 0.06 m, and in a small patch around the target (so the target is
  // accepted): the path from x = -0.05 to the target at x = 0.09 must leave the region.
  struct EdgeField {
    PlaneField inner;
    [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept {
      FieldSample s = inner.Evaluate(x);
      if (x.x() >= 0.06 && (x - Eigen::Vector3d(0.09, 0.0, 0.0)).norm() > 0.005) {
        s.status = FieldStatus::kOutsideTrustedRegion;
      }
      return s;
    }
  };
  const EdgeField edge{PlaneField{}};
  const Lmds on_edge(edge, Eigen::Vector3d(0.09, 0.0, 0.0));
  const PlannedTrajectory traj = IntegrateTrajectory(on_edge, Eigen::Vector3d(-0.05, 0.0, 0.03));
  EXPECT_EQ(traj.stop, StopReason::kLeftTrustedRegion);
  EXPECT_FALSE(traj.reached);
  for (const TrajectorySample& s : traj.samples) EXPECT_LT(s.x.x(), 0.06);
  EXPECT_GT(traj.samples.back().x.x(), 0.059);
}

TEST(Trajectory, StepLimitIsReported) {
  const PlaneField plane;
  const Lmds lmds(plane, Eigen::Vector3d(0.2, 0.0, 0.0));
  IntegrationOptions o;
  o.max_steps = 50;
  const PlannedTrajectory traj = IntegrateTrajectory(lmds, Eigen::Vector3d(0.0, 0.0, 0.05), o);
  EXPECT_EQ(traj.stop, StopReason::kStepLimit);
  EXPECT_FALSE(traj.reached);
  EXPECT_EQ(traj.steps, 50);
  EXPECT_GT(traj.final_error_m, 0.1);
}

TEST(Trajectory, BadStartsAreClearErrors) {
  SphereField field{Eigen::Vector3d(0.3, 0.0, 0.1), 0.12, std::nullopt};
  field.region = test::Box{Eigen::Vector3d(0.1, -0.2, 0.0), Eigen::Vector3d(0.5, 0.2, 0.35)};
  const Lmds lmds(field, Eigen::Vector3d(0.3, 0.0, 0.22));
  try {
    (void)IntegrateTrajectory(lmds, Eigen::Vector3d(0.3, 0.05, 0.2));  // 1.5 cm inside the sphere
    FAIL() << "a start below the surface was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("below the surface"));
    EXPECT_THAT(e.what(), HasSubstr("start"));
  }
  try {
    (void)IntegrateTrajectory(lmds, Eigen::Vector3d(0.3, 0.0, 0.5));  // above the trusted box
    FAIL() << "a start in unknown space was accepted";
  } catch (const SafetyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("start (0.3000, 0.0000, 0.5000) is in unknown space"));
  }
  EXPECT_THROW((void)IntegrateTrajectory(lmds, Eigen::Vector3d(NAN, 0.0, 0.3)), InputError);
  IntegrationOptions bad;
  bad.time_step = 0.0;
  EXPECT_THROW((void)IntegrateTrajectory(lmds, Eigen::Vector3d(0.3, 0.0, 0.3), bad), InputError);
  // A start just inside the allowed penetration is fine and climbs back to the level set.
  const Eigen::Vector3d shallow = field.center + (field.radius - 3e-4) * Eigen::Vector3d(0.0, 0.4, 1.0).normalized();
  const PlannedTrajectory ok = IntegrateTrajectory(lmds, shallow);
  EXPECT_TRUE(ok.reached);
  EXPECT_GT(Stats(field, ok, 0.0).min_offset, -3.01e-4);
}

}  // namespace
}  // namespace glide
