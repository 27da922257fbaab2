// The contact transition of docs/method.md section 3, on analytic surfaces: the impact bound
// against the simulation, the tare, and pressing while sliding.
//
// Pressing while sliding is the regime polishing lives in. The reference lands on a curved
// surface the way glide's planner lands (fast far away, at the controller's approach speed
// within the field's error band) and then slides along it at a feed of 1 to 5 cm/s, the
// pressing direction turning with the normal every tick. The field the reference follows
// is off the true surface by 0.5 mm plus a 0.2 mm ripple of 10 cm wavelength (the fitted
// fields' error on the seen surface of the synthetic shapes is 0.3-0.4 mm RMS). One set of
// gains for every stiffness from a soft pad to a stiff housing, with friction and noise.

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "control/contact_simulation.h"
#include "control/contact_surface.h"
#include "control/force_metrics.h"
#include "io/error.h"
#include "tests/support/analytic_shapes.h"

namespace glide::control {
namespace {

// A surface and the great circle the tool slides along: position and outward normal at
// arc length s [m], and the true surface's signed distance.
struct Track {
  std::string name;
  Eigen::Vector3d center;
  double radius = 0.0;
  Eigen::Vector3d Normal(double s) const {
    const double angle = -0.6 + s / radius;  // from 0.6 rad before the top
    return {std::sin(angle), 0.0, std::cos(angle)};
  }
};

struct SlideResult {
  ForceMetrics metrics;
  bool retracted = false;
};

SlideResult Slide(const ContactSurface& truth, const Track& track, double feed, double stiffness) {
  ControllerOptions controller;
  SimulationOptions options;
  options.environment.stiffness = stiffness;
  options.environment.friction = 0.3;
  options.sensor.seed = 17;
  controller.plant = PlantOf(options);
  ContactSimulation simulation(truth, controller, options);
  const double landing_speed = ApproachSpeed(controller, 10.0);
  const double band = 0.001;
  const double period = controller.period;
  const auto field_error = [](double s) { return 0.0005 + 0.0002 * std::sin(2.0 * M_PI * s / 0.1); };
  // The landing: 3 cm above the field at 5 cm/s, capped at the landing speed plus 30 /s
  // times the height above the band (the planner's cap).
  double height = 0.03;
  double s = 0.0;
  const double slide_length = std::min(0.6 * track.radius, 4.0 * feed);  // at least a second of sliding
  std::vector<SimulationTick> log;
  SlideResult result;
  for (double t = 0.0; s < slide_length; t += period) {
    const double cap = landing_speed + 30.0 * std::max(0.0, height - band);
    height = std::max(0.0, height - period * std::min(0.05, cap));
    if (height <= 0.0 && simulation.controller().contact_made()) s += feed * period;
    ToolReference reference;
    reference.normal = track.Normal(s);
    reference.position = track.center + (track.radius + field_error(s) + height) * reference.normal;
    reference.height = height;
    reference.desired_force = 10.0;
    log.push_back(simulation.Step(reference));
    result.retracted = result.retracted || IsRetract(log.back().status);
    if (t > 20.0) break;
  }
  ToolReference last;
  last.normal = track.Normal(s);
  last.position = track.center + (track.radius + field_error(s)) * last.normal;
  last.height = 0.0;
  HoldAtEnd(simulation, last, 1.0, log);
  for (const SimulationTick& tick : log) result.retracted = result.retracted || IsRetract(tick.status);
  result.metrics = ComputeForceMetrics(log);
  return result;
}

// The normalised overshoot OS(zeta) of m y'' + b y' + k y = 0 from y(0) = -1 with
// y'(0) = 1 / (2 zeta) (time in 1 / omega), by a fine explicit integration.
double NormalisedOvershoot(double zeta) {
  double y = -1.0, v = 1.0 / (2.0 * zeta), best = -1.0;
  const double dt = 1e-4;
  for (int i = 0; i < 400000; ++i) {
    v += (-2.0 * zeta * v - y) * dt;
    y += v * dt;
    best = std::max(best, y);
  }
  return std::max(0.0, best);
}

// Holds the reference on the planned level (h = 0) 3 mm above a plane: the tool finds the
// surface at the law's own approach speed. Noise-free.
std::vector<SimulationTick> PressFromAbove(double stiffness, double period, double bias = 0.0, double noise = 0.0) {
  ControllerOptions controller;
  controller.period = period;
  SimulationOptions options;
  options.sensor.noise_std = noise;
  options.sensor.bias(2) = bias;
  options.environment.stiffness = stiffness;
  controller.plant = PlantOf(options);
  PlaneSurface plane({0.0, 0.0, -0.003}, {0.0, 0.0, 1.0});
  ContactSimulation simulation(plane, controller, options);
  std::vector<SimulationTick> log;
  for (int n = 0; n < static_cast<int>(std::lround(3.0 / period)); ++n) {
    ToolReference reference;
    reference.position = Eigen::Vector3d::Zero();
    reference.height = 0.0;
    reference.desired_force = 10.0;
    log.push_back(simulation.Step(reference));
  }
  return log;
}

TEST(ContactTransition, ImpactOvershootIsWithinTheBoundOfTheDampingRatioAtContact) {
  const ControllerOptions defaults;
  const double zeta = defaults.contact.damping_ratio;
  EXPECT_NEAR(NormalisedOvershoot(0.8), 0.022, 0.001);  // the docs' table
  EXPECT_NEAR(NormalisedOvershoot(0.5), 0.298, 0.002);
  EXPECT_EQ(NormalisedOvershoot(1.0), 0.0);
  for (double period : {0.008, 0.002}) {
    for (double stiffness : {1000.0, 5000.0, 20000.0, 50000.0}) {
      const auto log = PressFromAbove(stiffness, period);
      const ForceMetrics m = ComputeForceMetrics(log);
      ASSERT_TRUE(m.contact);
      // The speed the tool met the surface at: the law's own, F_d / b(k_max).
      std::size_t first = 0;
      while (log[first].penetration <= 0.0) ++first;
      const double speed = (log[first].position.z() - log[first - 1].position.z()) / -period;
      std::printf("[impact] T %.3f s  k_e %6.0f  speed %.4f m/s (F_d / b %.4f)  overshoot %.3f N\n", period, stiffness,
                  speed, ApproachSpeed(defaults, 10.0), m.contact_overshoot_N);
      EXPECT_NEAR(speed, ApproachSpeed(defaults, 10.0), 0.05 * ApproachSpeed(defaults, 10.0));
      // At the stiff end the damping stays at its prior, and the linear bound holds.
      if (stiffness == defaults.plant.stiffness_max) {
        EXPECT_LE(m.contact_overshoot_N, NormalisedOvershoot(zeta) * 10.0 + 0.02);
      }
      // Elsewhere the schedule lowers b during the rise; the impact stays under half the
      // 1 N allowed, the rest being the sensor's noise and the field's error.
      EXPECT_LE(m.contact_overshoot_N, 0.5);
    }
  }
}

TEST(ContactTransition, TheSensorBiasIsTaredBeforeContact) {
  for (double bias : {-1.0, 1.0}) {
    const auto log = PressFromAbove(5000.0, 0.008, bias, 0.3);
    const ForceMetrics m = ComputeForceMetrics(log);
    ASSERT_TRUE(m.HasSteadyState());
    EXPECT_NEAR(m.force_mean_N, 10.0, 0.05) << bias;  // the true force, not the biased reading
    EXPECT_LE(m.contact_overshoot_N, 1.0) << bias;
  }
  // Without the tare a 1 N bias is 1 N of steady error (the controller regulates the reading).
  ControllerOptions untared;
  untared.contact.tare_time = 0.0;
  SimulationOptions options;
  options.sensor.bias(2) = 1.0;
  untared.plant = PlantOf(options);
  PlaneSurface plane({0.0, 0.0, -0.003}, {0.0, 0.0, 1.0});
  ContactSimulation simulation(plane, untared, options);
  std::vector<SimulationTick> log;
  for (int n = 0; n < 375; ++n) {
    ToolReference reference;
    reference.position = Eigen::Vector3d::Zero();
    reference.height = 0.0;
    log.push_back(simulation.Step(reference));
  }
  EXPECT_NEAR(ComputeForceMetrics(log).force_mean_N, 9.0, 0.1);
}

TEST(Sliding, CurvedSurfacesAtOneToFiveCentimetresPerSecondHoldTheBandForEveryStiffness) {
  const Track sphere{"sphere r 5 cm", {0.0, 0.0, -0.05}, 0.05};
  const SphereSurface sphere_surface(sphere.center, sphere.radius);
  // The lying cylinder (r = 4 cm along x) through Embree, slid around its circumference.
  const test::Shape cylinder_shape = test::LyingCylinder();
  const TriangleMesh cylinder_mesh = test::Triangulate(cylinder_shape);
  const MeshContactSurface cylinder_surface(cylinder_mesh);
  const Track cylinder{"cylinder r 4 cm", {0.0, 0.0, 0.0}, 0.04};
  // Around the cylinder's axis (x): the normal turns in the y-z plane.
  struct Rotated final : ContactSurface {
    const ContactSurface* base;
    explicit Rotated(const ContactSurface& b) : base(&b) {}
    // Maps the track's x-z plane onto the cylinder's y-z plane.
    SurfaceQuery Query(const Eigen::Vector3d& p) const noexcept override {
      SurfaceQuery q = base->Query({0.0, p.x(), p.z()});
      q.normal = {q.normal.y(), 0.0, q.normal.z()};
      return q;
    }
  } cylinder_in_plane(cylinder_surface);

  for (const auto& [track, surface] : {std::pair<const Track*, const ContactSurface*>{&sphere, &sphere_surface},
                                       std::pair<const Track*, const ContactSurface*>{&cylinder, &cylinder_in_plane}}) {
    for (double feed : {0.01, 0.02, 0.05}) {
      for (double stiffness : {1000.0, 5000.0, 20000.0, 50000.0}) {
        const SlideResult r = Slide(*surface, *track, feed, stiffness);
        const ForceMetrics& m = r.metrics;
        std::printf("[sliding] %-16s feed %.2f m/s  k_e %6.0f  overshoot %.3f N  rms %.3f N  max %.3f N%s\n",
                    track->name.c_str(), feed, stiffness, m.contact_overshoot_N, m.force_rms_error_N,
                    m.force_max_abs_error_N, r.retracted ? "  RETRACTED" : "");
        const std::string what = track->name + " feed " + std::to_string(feed) + " k_e " + std::to_string(stiffness);
        ASSERT_TRUE(m.HasSteadyState()) << what;
        EXPECT_FALSE(r.retracted) << what;
        EXPECT_LE(m.force_max_abs_error_N, 1.0) << what;
        EXPECT_LE(m.force_rms_error_N, 0.3) << what;
      }
    }
  }
}

// The feed the force loop can follow. The field says the surface is the plane z = 0; the
// true surface is that plane up to x = kink and rises at `slope` after it (a facet edge the
// field does not see): a half-space union, its signed distance the smaller of the two.
class KinkedPlane final : public ContactSurface {
 public:
  KinkedPlane(double kink, double slope) : kink_(kink), slope_(slope) {}
  [[nodiscard]] SurfaceQuery Query(const Eigen::Vector3d& p) const noexcept override {
    const double norm = std::sqrt(1.0 + slope_ * slope_);
    const double flat = p.z();
    const double ramp = (p.z() - slope_ * (p.x() - kink_)) / norm;
    SurfaceQuery q;
    q.found = true;
    q.signed_distance = std::min(flat, ramp);
    q.normal = flat <= ramp ? Eigen::Vector3d(0.0, 0.0, 1.0) : Eigen::Vector3d(-slope_ / norm, 0.0, 1.0 / norm);
    return q;
  }

 private:
  double kink_, slope_;
};

struct Replayed {
  std::vector<SimulationTick> log;
  ForceMetrics metrics;
  double b = 0.0;  // the damping scheduled after the rise [N s/m]
};

// Replays a slide along z = 0 from x = 0 to `length` at `feed`, starting in contact (the
// truth 0.5 mm above the reference at the start), noise-free, then a 1 s hold.
Replayed ReplaySlide(const ContactSurface& truth, double feed, double length, double stiffness,
                     const ContactOptions& contact) {
  ControllerOptions controller;
  controller.contact = contact;
  controller.contact.tare_time = 0.0;
  SimulationOptions options;
  options.environment.stiffness = stiffness;
  options.sensor.noise_std = 0.0;
  controller.plant = PlantOf(options);
  std::vector<TrajectorySample> trajectory(2);
  trajectory[1].t = length / feed;
  trajectory[1].x = Eigen::Vector3d(length, 0.0, 0.0);
  Replayed out;
  out.log = ReplayTrajectory(trajectory, truth, controller, options, 10.0, 1.0);
  out.metrics = ComputeForceMetrics(out.log);
  out.b = 2.0 * contact.damping_ratio * std::sqrt(controller.gains.m(2) * (controller.gains.k(2) + stiffness));
  return out;
}

ContactOptions FixedClock() {
  ContactOptions contact;
  contact.unresolved_slope = 0.0;
  return contact;
}

TEST(FeedTheLoopCanFollow, InContactTheReferenceSlidesNoFasterThanTheBudgetOverTheSlopeAllows) {
  const PlaneSurface plane({0.0, 0.0, 0.0005}, {0.0, 0.0, 1.0});
  const ContactOptions contact;
  for (double stiffness : {1000.0, 5000.0, 50000.0}) {
    const Replayed r = ReplaySlide(plane, 0.02, 0.06, stiffness, contact);
    const double limit = std::min(0.02, contact.tracking_budget / (r.b * contact.unresolved_slope));
    double fastest = 0.0;
    std::size_t at_limit = 0, sliding = 0;
    for (std::size_t i = 1; i < r.log.size(); ++i) {
      const double speed = (r.log[i].reference - r.log[i - 1].reference).norm() / 0.008;
      if (r.log[i].t < 0.5 || speed == 0.0) continue;  // the rise; the hold
      fastest = std::max(fastest, speed);
      ++sliding;
      if (speed > 0.98 * limit) ++at_limit;
    }
    std::printf("[feed] k_e %6.0f  b %.0f N s/m  limit %.2f mm/s  fastest %.2f mm/s  ticks %zu\n", stiffness, r.b,
                limit * 1e3, fastest * 1e3, r.log.size());
    EXPECT_LE(fastest, limit * (1.0 + 1e-6)) << stiffness;
    EXPECT_GE(at_limit, sliding * 9 / 10) << stiffness;  // and no slower than that on a flat plane
    // The whole slide is replayed: the reference ends on the trajectory's last point.
    EXPECT_EQ(r.log.back().reference, Eigen::Vector3d(0.06, 0.0, 0.0)) << stiffness;
    EXPECT_LE(r.metrics.force_max_abs_error_N, contact.tracking_budget) << stiffness;
  }
}

TEST(FeedTheLoopCanFollow, AnUnseenKinkAtTheStiffEndCostsAtMostTheBudget) {
  // An 11 degree kink at 2 cm/s on a 50,000 N/m housing: at the planned feed the loop lags
  // the rising surface by b v s = 1010 * 0.02 * 0.2 = 4 N; at the feed it can follow, by the
  // budget times slope / unresolved_slope.
  const KinkedPlane truth(0.02, 0.2);
  const Replayed followed = ReplaySlide(truth, 0.02, 0.05, 50000.0, ContactOptions{});
  const Replayed planned = ReplaySlide(truth, 0.02, 0.05, 50000.0, FixedClock());
  std::printf("[feed] kink 0.2 at 50000 N/m: max error %.3f N at the feed the loop can follow, %.3f N at the plan's\n",
              followed.metrics.force_max_abs_error_N, planned.metrics.force_max_abs_error_N);
  EXPECT_GT(planned.metrics.force_max_abs_error_N, 3.0);
  EXPECT_LE(followed.metrics.force_max_abs_error_N, 1.0);
  EXPECT_EQ(followed.log.back().reference, Eigen::Vector3d(0.05, 0.0, 0.0));
}

TEST(FeedTheLoopCanFollow, OptionsOutOfRangeAreRefused) {
  const auto refused = [](auto change) {
    ControllerOptions o;
    change(o.contact);
    EXPECT_THROW(ForceController{o}, InputError);
  };
  refused([](ContactOptions& c) { c.tracking_budget = 0.0; });
  refused([](ContactOptions& c) { c.unresolved_slope = -0.1; });
  refused([](ContactOptions& c) { c.unresolved_slope = std::nan(""); });
  refused([](ContactOptions& c) { c.tracking_budget = std::nan(""); });
}

}  // namespace
}  // namespace glide::control
