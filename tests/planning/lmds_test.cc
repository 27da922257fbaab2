// LMDS mathematics on analytic fields: R(x) is a rotation everywhere (singular points
// included), condition (7), agreement with Algorithm 1 as written (signs corrected),
// target projection and input checks.

#include "planning/lmds.h"

#include <cmath>
#include <numbers>
#include <random>
#include <string>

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

static_assert(DistanceFieldLike<SphereField>);
static_assert(DistanceFieldLike<DistanceField>);

Eigen::Vector3d RandomUnit(std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Vector3d u;
  do {
    u = Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
  } while (u.norm() < 1e-6);
  return u.normalized();
}

void ExpectRotation(const LmdsState& s, const std::string& where) {
  EXPECT_LT((s.R.transpose() * s.R - Eigen::Matrix3d::Identity()).norm(), 1e-12) << where;
  EXPECT_NEAR(s.R.determinant(), 1.0, 1e-12) << where;
  EXPECT_TRUE(s.R.allFinite()) << where;
  EXPECT_NEAR(s.axis.norm(), 1.0, 1e-12) << where;
  EXPECT_NEAR(s.axis.dot(s.field.normal), 0.0, 1e-12) << where;
  EXPECT_GE(s.angle, 0.0) << where;
  EXPECT_LE(s.angle, std::numbers::pi) << where;
}

SphereField Sphere() { return SphereField{Eigen::Vector3d(0.3, 0.0, 0.2), 0.15, std::nullopt}; }

Eigen::Vector3d OnSphere(const SphereField& f, const Eigen::Vector3d& dir, double gamma) {
  return f.center + (f.radius + gamma) * dir.normalized();
}

TEST(Lmds, RotationIsOrthonormalWithDeterminantOneEverywhere) {
  const SphereField field = Sphere();
  const Eigen::Vector3d target = OnSphere(field, Eigen::Vector3d(0.2, 0.1, 1.0), 0.0);
  for (double tool_radius : {0.0, 0.005}) {
    LmdsOptions options;
    options.tool_radius = tool_radius;
    const Lmds lmds(field, target, options);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> gamma(-0.05, 0.12);
    for (int i = 0; i < 2000; ++i) {
      const Eigen::Vector3d x = OnSphere(field, RandomUnit(rng), gamma(rng));
      const LmdsState s = lmds.Evaluate(x);
      ASSERT_EQ(s.status, LmdsStatus::kOk);
      ExpectRotation(s, "random x #" + std::to_string(i));
    }
    // The singular points: at x*, straight above and below it (p = 0), the antipode
    // (p = 0 on the level set), and points within 1e-9 m of the singular line.
    const Eigen::Vector3d n_star = (lmds.target() - field.center).normalized();
    const Eigen::Vector3d side = internal::AnyOrthogonal(n_star);
    for (const Eigen::Vector3d& x :
         {lmds.target(), Eigen::Vector3d(lmds.target() + 0.05 * n_star), Eigen::Vector3d(lmds.target() - 0.01 * n_star),
          Eigen::Vector3d(field.center - (field.radius + tool_radius) * n_star),
          Eigen::Vector3d(lmds.target() + 0.03 * n_star + 1e-9 * side), Eigen::Vector3d(lmds.target() + 1e-12 * side)}) {
      const LmdsState s = lmds.Evaluate(x);
      ASSERT_EQ(s.status, LmdsStatus::kOk);
      ExpectRotation(s, "singular point " + internal::FormatPoint(x));
    }
    // At x* itself the velocity is zero: the target is held.
    EXPECT_LT(lmds.Evaluate(lmds.target()).velocity.norm(), 1e-6 * options.kappa);
  }
}

TEST(Lmds, ConditionSevenApproachInFreeSpaceTangentialInContact) {
  // Condition (7) with the outward normal: g.n < 0 in free space, g.n = 0 in contact.
  const WavyField wavy;
  const SphereField sphere = Sphere();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  std::uniform_real_distribution<double> height(1e-5, 0.1);
  for (double contact_gain : {0.0, 10.0}) {
    for (double tool_radius : {0.0, 0.004}) {
      LmdsOptions options;
      options.contact_gain = contact_gain;
      options.tool_radius = tool_radius;
      const Lmds on_wavy(wavy, Eigen::Vector3d(0.02, 0.03, wavy.Height(0.02, 0.03) + tool_radius), options);
      const Lmds on_sphere(sphere, OnSphere(sphere, Eigen::Vector3d(0, 0, 1), tool_radius), options);
      for (int i = 0; i < 1000; ++i) {
        // Free space on the wavy sheet: Gamma - tool_radius = height > 0.
        const double x = u(rng), y = u(rng);
        const Eigen::Vector3d above(x, y, wavy.Height(x, y) + tool_radius + height(rng));
        const LmdsState free = on_wavy.Evaluate(above);
        ASSERT_GT(free.field.gamma - tool_radius, 0.0);
        EXPECT_LT(free.velocity.dot(free.field.normal), 0.0) << internal::FormatPoint(above);
        // Contact: exactly on the level set Gamma = tool_radius.
        const Eigen::Vector3d contact(x, y, wavy.Height(x, y) + tool_radius);
        const LmdsState touch = on_wavy.Evaluate(contact);
        EXPECT_NEAR(touch.velocity.dot(touch.field.normal), 0.0, 1e-12) << internal::FormatPoint(contact);
        // Same on the sphere, whose level sets are curved in every direction.
        const Eigen::Vector3d dir = RandomUnit(rng);
        const LmdsState sf = on_sphere.Evaluate(OnSphere(sphere, dir, tool_radius + height(rng)));
        EXPECT_LT(sf.velocity.dot(sf.field.normal), 0.0);
        const LmdsState sc = on_sphere.Evaluate(OnSphere(sphere, dir, tool_radius));
        EXPECT_NEAR(sc.velocity.dot(sc.field.normal), 0.0, 1e-12);
        // Below the level set the system pushes back out.
        const LmdsState below = on_sphere.Evaluate(OnSphere(sphere, dir, tool_radius - height(rng) * 0.2));
        EXPECT_GT(below.velocity.dot(below.field.normal), 0.0);
      }
    }
  }
}

TEST(Lmds, MatchesAlgorithmOneWithCorrectedSigns) {
  // An independent transcription of Algorithm 1 (v_d = x* - x, mu = (-n) x p) with the
  // taper; singular blend, contact term and landing off, so the two must agree to rounding.
  const WavyField field;
  LmdsOptions options;
  options.singular_radius = 0.0;
  options.contact_gain = 0.0;
  options.landing_speed = 0.0;
  options.feed = 0.0;
  const Eigen::Vector3d target(0.01, -0.02, field.Height(0.01, -0.02));
  const Lmds lmds(field, target, options);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  std::uniform_real_distribution<double> height(-0.02, 0.1);
  for (int i = 0; i < 1000; ++i) {
    const double x = u(rng), y = u(rng);
    const Eigen::Vector3d p_x(x, y, field.Height(x, y) + height(rng));
    const FieldSample fs = field.Evaluate(p_x);
    const Eigen::Vector3d n = fs.normal;
    const Eigen::Vector3d v_d = lmds.target() - p_x;
    const Eigen::Vector3d p = (Eigen::Matrix3d::Identity() - n * n.transpose()) * v_d;
    const Eigen::Vector3d mu = (-n).cross(p).normalized();
    const double w = (1.0 - std::tanh(options.v * fs.gamma)) * std::acos((-n).dot(p) / p.norm());
    Eigen::Matrix3d k;
    k << 0, -mu.z(), mu.y(), mu.z(), 0, -mu.x(), -mu.y(), mu.x(), 0;
    const Eigen::Matrix3d r = Eigen::Matrix3d::Identity() + std::sin(w) * k + (1 - std::cos(w)) * k * k;
    const double s = std::min(1.0, v_d.norm() / options.taper_radius);
    const Eigen::Vector3d expected = options.kappa * s * r * (-n);
    const LmdsState got = lmds.Evaluate(p_x);
    EXPECT_LT((got.velocity - expected).norm(), 1e-13) << internal::FormatPoint(p_x);
    EXPECT_NEAR(got.velocity.norm(), options.kappa * s, 1e-13);  // a rotation keeps the speed
    EXPECT_NEAR(got.angle, w, 1e-12);
  }
}

TEST(Lmds, SingularLineMovesStraightTowardTheTarget) {
  const SphereField field = Sphere();
  const Lmds lmds(field, OnSphere(field, Eigen::Vector3d(0.3, -0.2, 1.0), 0.0));
  const Eigen::Vector3d n_star = (lmds.target() - field.center).normalized();
  // Straight above x*: p = 0, the velocity is -n at full speed (not frozen, not sideways).
  const LmdsState above = lmds.Evaluate(lmds.target() + 0.05 * n_star);
  EXPECT_NEAR(above.angle, 0.0, 1e-12);
  EXPECT_GT(-above.velocity.dot(n_star), 0.99 * lmds.options().kappa);
  EXPECT_LT((above.velocity - above.velocity.dot(n_star) * n_star).norm(), 1e-12);
  // Straight below x*: the velocity is +n, back out toward x*.
  const LmdsState below = lmds.Evaluate(lmds.target() - 0.005 * n_star);
  EXPECT_NEAR(below.angle, std::numbers::pi, 1e-12);
  EXPECT_GT(below.velocity.dot(n_star), 0.0);
  EXPECT_LT((below.velocity - below.velocity.dot(n_star) * n_star).norm(), 1e-12);
  // The blend is continuous: 1e-9 m off the line the velocity barely differs.
  const Eigen::Vector3d side = internal::AnyOrthogonal(n_star);
  const LmdsState near = lmds.Evaluate(lmds.target() + 0.05 * n_star + 1e-9 * side);
  EXPECT_LT((near.velocity - above.velocity).norm(), 1e-6);
}

TEST(Lmds, LandingAndFeedCapTheSpeedWithinTheBandOnly) {
  const PlaneField plane;
  LmdsOptions paper;
  paper.landing_speed = 0.0;
  paper.feed = 0.0;
  LmdsOptions landing;  // the defaults: 7 mm/s toward the surface, 2 cm/s along it, band 1 mm
  const Eigen::Vector3d target(0.1, 0.0, 0.0);
  const Lmds free(plane, target, paper);
  const Lmds capped(plane, target, landing);
  for (double height : {0.0, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.05}) {
    const Eigen::Vector3d x(-0.05, 0.02, height);
    const LmdsState a = free.Evaluate(x), b = capped.Evaluate(x);
    const double over = std::max(0.0, height - landing.landing_band);
    const double normal_cap = landing.landing_speed + landing.landing_rate * over;
    const double feed_cap = landing.feed * (1.0 + over / landing.landing_band);
    const Eigen::Vector3d n = a.field.normal;
    const Eigen::Vector3d ta = a.velocity - n * n.dot(a.velocity), tb = b.velocity - n * n.dot(b.velocity);
    EXPECT_NEAR(-n.dot(b.velocity), std::min(-n.dot(a.velocity), normal_cap), 1e-12) << height;
    EXPECT_NEAR(tb.norm(), std::min(ta.norm(), feed_cap), 1e-12) << height;
    if (ta.norm() > 0.0) {
      EXPECT_GT(ta.normalized().dot(tb.normalized()), 1.0 - 1e-12) << height;  // same direction
    }
    EXPECT_LE(b.velocity.dot(n), 0.0) << height;  // condition (7) kept above the level set
  }
  // Five centimetres up neither cap binds: the paper's velocity.
  const Eigen::Vector3d high(-0.05, 0.02, 0.05);
  EXPECT_LT((free.Evaluate(high).velocity - capped.Evaluate(high).velocity).norm(), 1e-15);
}

TEST(Lmds, SpeedTapersToZeroAtTheTarget) {
  const PlaneField plane;
  LmdsOptions options;
  options.taper_radius = 0.02;
  options.feed = 0.0;  // the paper's taper alone
  const Lmds lmds(plane, Eigen::Vector3d(0.1, 0.0, 0.0), options);
  for (double d : {0.03, 0.02, 0.01, 0.001, 1e-5}) {
    const LmdsState s = lmds.Evaluate(Eigen::Vector3d(0.1 - d, 0.0, 0.0));  // on the surface
    EXPECT_NEAR(s.velocity.norm(), options.kappa * std::min(1.0, d / options.taper_radius), 1e-12) << d;
    EXPECT_GT(s.velocity.x(), 0.0);  // toward the target, tangential
    EXPECT_NEAR(s.velocity.z(), 0.0, 1e-15);
  }
}

TEST(Lmds, TargetIsProjectedOntoTheToolLevelSet) {
  const SphereField field = Sphere();
  std::mt19937 rng(5);
  for (double tool_radius : {0.0, 0.003, 0.008}) {
    for (int i = 0; i < 20; ++i) {
      LmdsOptions options;
      options.tool_radius = tool_radius;
      const Eigen::Vector3d dir = RandomUnit(rng);
      const double off = std::uniform_real_distribution<double>(-0.009, 0.009)(rng);
      const Lmds lmds(field, OnSphere(field, dir, tool_radius + off), options);
      EXPECT_NEAR(field.Evaluate(lmds.target()).gamma, tool_radius, 1e-7);
      // On a sphere, Newton along the gradient is the radial projection.
      EXPECT_LT((lmds.target() - OnSphere(field, dir, tool_radius)).norm(), 1e-7);
    }
  }
  // The wavy sheet's gradient is not unit: several Newton steps are needed.
  const WavyField wavy;
  const Lmds on_wavy(wavy, Eigen::Vector3d(0.05, 0.02, wavy.Height(0.05, 0.02) + 0.006));
  EXPECT_NEAR(wavy.Evaluate(on_wavy.target()).gamma, 0.0, 1e-7);
}

TEST(Lmds, RejectsBadTargetsAndOptions) {
  SphereField field = Sphere();
  field.region = test::Box{Eigen::Vector3d(0.0, -0.3, 0.0), Eigen::Vector3d(0.6, 0.3, 0.5)};
  const Eigen::Vector3d up(0, 0, 1);
  try {
    const Lmds lmds(field, OnSphere(field, up, 0.05));
    FAIL() << "a target 5 cm off the surface was accepted";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("off the surface"));
    EXPECT_THAT(e.what(), HasSubstr("target"));
  }
  try {
    const Lmds lmds(field, Eigen::Vector3d(0.9, 0.0, 0.2));
    FAIL() << "a target in unknown space was accepted";
  } catch (const SafetyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("target (0.9000, 0.0000, 0.2000) is in unknown space"));
  }
  EXPECT_THROW(Lmds(field, Eigen::Vector3d(NAN, 0, 0)), InputError);
  const auto with = [&](auto edit) {
    LmdsOptions o;
    edit(o);
    return o;
  };
  const Eigen::Vector3d target = OnSphere(field, up, 0.0);
  try {
    const Lmds lmds(field, target, with([](LmdsOptions& o) { o.kappa = -0.2; }));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("kappa"));
  }
  EXPECT_THROW(Lmds(field, target, with([](LmdsOptions& o) { o.v = 0.0; })), InputError);
  EXPECT_THROW(Lmds(field, target, with([](LmdsOptions& o) { o.taper_radius = 0.0; })), InputError);
  EXPECT_THROW(Lmds(field, target, with([](LmdsOptions& o) { o.tool_radius = -1e-3; })), InputError);
  EXPECT_THROW(Lmds(field, target, with([](LmdsOptions& o) { o.contact_band = NAN; })), InputError);
  EXPECT_THROW(Lmds(field, target, with([](LmdsOptions& o) { o.projection_iterations = 0; })), InputError);
}

TEST(Lmds, UntrustedFieldGivesZeroVelocityAndAStatus) {
  SphereField field = Sphere();
  field.region = test::Box{Eigen::Vector3d(0.0, -0.3, 0.0), Eigen::Vector3d(0.6, 0.3, 0.5)};
  const Lmds lmds(field, OnSphere(field, Eigen::Vector3d(0, 0, 1), 0.0));
  const LmdsState s = lmds.Evaluate(Eigen::Vector3d(0.3, 0.0, 0.9));
  EXPECT_EQ(s.status, LmdsStatus::kFieldUntrusted);
  EXPECT_EQ(s.velocity, Eigen::Vector3d::Zero());
}

TEST(Lmds, DesiredToolOrientationPointsIntoTheSurface) {
  std::mt19937 rng(9);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d n = RandomUnit(rng);
    const Eigen::Vector3d heading = RandomUnit(rng);
    const Eigen::Matrix3d r = DesiredToolRotation(n, heading);
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_LT((r.col(2) + n).norm(), 1e-12);                // tool axis along -n
    EXPECT_GE(r.col(0).dot(heading), -1e-12);                // x toward the heading
  }
  const Eigen::Matrix3d degenerate = DesiredToolRotation(Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(degenerate.determinant(), 1.0, 1e-12);
  // And the state's tool axis is -n.
  const SphereField field = Sphere();
  const Lmds lmds(field, OnSphere(field, Eigen::Vector3d(0, 0, 1), 0.0));
  const LmdsState s = lmds.Evaluate(OnSphere(field, Eigen::Vector3d(1, 0, 1), 0.02));
  EXPECT_LT((s.tool_axis + s.field.normal).norm(), 1e-15);
}

}  // namespace
}  // namespace glide
