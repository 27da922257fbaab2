#include "control/contact_simulation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "control/force_metrics.h"
#include "control/stability.h"
#include "io/error.h"
#include "io/formats.h"
#include "tests/control/test_meshes.h"
#include "tests/support/test_support.h"

namespace glide::control {
namespace {

SimulationOptions Quiet() {
  SimulationOptions o;
  o.sensor.noise_std = 0.0;
  return o;
}

// Holds the reference at the origin above a plane at height `surface_z` and returns the log.
std::vector<SimulationTick> PressOnPlane(const ControllerOptions& controller, const SimulationOptions& options,
                                         double surface_z, double duration,
                                         const std::function<double(double)>& desired) {
  PlaneSurface plane({0.0, 0.0, surface_z}, {0.0, 0.0, 1.0});
  ContactSimulation simulation(plane, controller, options);
  std::vector<SimulationTick> log;
  const int ticks = static_cast<int>(std::round(duration / controller.period));
  for (int n = 0; n < ticks; ++n) {
    ToolReference reference;
    reference.position = Eigen::Vector3d::Zero();
    reference.normal = Eigen::Vector3d::UnitZ();
    reference.desired_force = desired(n * controller.period);
    log.push_back(simulation.Step(reference));
  }
  return log;
}

double MeanTrueForce(const std::vector<SimulationTick>& log, double from, double to) {
  double sum = 0.0;
  int count = 0;
  for (const auto& s : log) {
    if (s.t >= from && s.t < to) {
      sum += s.f_true;
      ++count;
    }
  }
  return count > 0 ? sum / count : std::nan("");
}

double MaxAbsError(const std::vector<SimulationTick>& log, std::size_t from, std::size_t to) {
  double worst = 0.0;
  for (std::size_t i = from; i < to && i < log.size(); ++i) worst = std::max(worst, std::abs(log[i].f_true - log[i].f_desired));
  return worst;
}

TEST(ContactSimulation, IntegralAdmittanceHasZeroSteadyErrorForUnknownStiffnessAndHeight) {
  const auto step = [](double t) { return t < 3.0 ? 10.0 : 15.0; };
  for (double ke : {2000.0, 5000.0, 12000.0}) {
    for (double height : {-0.003, 0.0, 0.001}) {
      ControllerOptions controller;  // assumes k_e = 5000 N/m: the true one is unknown to it
      controller.contact.tare_time = 0.0;  // a surface 1 mm above the reference: in contact from the start
      SimulationOptions options = Quiet();
      options.environment.stiffness = ke;
      const auto log = PressOnPlane(controller, options, height, 6.0, step);
      EXPECT_NEAR(MeanTrueForce(log, 2.5, 3.0), 10.0, 0.01) << "ke " << ke << " height " << height;
      EXPECT_NEAR(MeanTrueForce(log, 5.5, 6.0), 15.0, 0.01) << "ke " << ke << " height " << height;

      // Plain admittance settles where K e = F_d - F and F = k_e (e - height): an error that
      // depends on the unknown k_e and height (the paper's motivation for K_i).
      controller.kind = ControllerKind::kAdmittance;
      const auto plain = PressOnPlane(controller, options, height, 6.0, step);
      const double k = controller.gains.k(2);
      const double e = (15.0 - ke * height) / (k + ke);  // penetration = height + e
      EXPECT_NEAR(MeanTrueForce(plain, 5.5, 6.0), 15.0 - k * e, 1e-3) << "ke " << ke << " height " << height;
    }
  }
}

TEST(ContactSimulation, SinusoidalDesiredForceGivesTheBoundedErrorOfTheLinearAnalysis) {
  ControllerOptions controller;
  controller.period = 0.001;
  controller.protection.enabled = false;
  SimulationOptions options = Quiet();
  options.environment.bonded = true;
  const double omega = 2.0 * M_PI * 0.5;
  const double amplitude = 2.0;
  const auto log =
      PressOnPlane(controller, options, -0.002, 12.0, [&](double t) { return 10.0 + amplitude * std::sin(omega * t); });
  double worst = 0.0;
  for (const auto& s : log) {
    if (s.t > 8.0) worst = std::max(worst, std::abs(s.f_true - s.f_desired));
  }
  // E(s)/R(s) = (m s^3 + b s^2 + k s) / (m s^3 + b s^2 + (k + k_e) s + k_i k_e) (Eq. 30) at s = j omega.
  const double m = controller.gains.m(2), b = controller.gains.b(2), k = controller.gains.k(2),
               ki = controller.gains.ki(2), ke = options.environment.stiffness;
  const std::complex<double> s(0.0, omega);
  const std::complex<double> transfer =
      (m * s * s * s + b * s * s + k * s) / (m * s * s * s + b * s * s + (k + ke) * s + ki * ke);
  const double predicted = amplitude * std::abs(transfer);
  EXPECT_GT(predicted, 0.01);
  EXPECT_NEAR(worst, predicted, 0.1 * predicted);
  EXPECT_LT(worst, 0.25);
}

// Runs the linear loop (bonded spring, protections off, no noise) long enough for the
// spectral radius to change the error 1000-fold, and compares its envelope early and late.
struct Envelope {
  double early = 0.0;
  double late = 0.0;
};

Envelope LinearRun(ControllerKind kind, double period, double ki) {
  ControllerOptions controller;
  controller.kind = kind;
  controller.period = period;
  controller.gains.ki(2) = ki;
  controller.protection.enabled = false;
  controller.enforce_stability_bound = false;
  SimulationOptions options = Quiet();
  options.environment.bonded = true;
  const internal::AxisGains gains{controller.gains.m(2), controller.gains.b(2), controller.gains.k(2), ki};
  const double radius = DiscreteSpectralRadius(kind, gains, period, PlantOf(options));
  const double ticks = std::min(std::log(1000.0) / std::abs(std::log(radius)), 400000.0);
  const auto log = PressOnPlane(controller, options, -0.002, ticks * period, [](double) { return 10.0; });
  const std::size_t n = log.size();
  return {MaxAbsError(log, n / 10, n / 5), MaxAbsError(log, n - n / 10, n)};
}

TEST(ContactSimulation, ContinuousBoundSeparatesSettlingFromDivergenceAtSmallPeriod) {
  const ControllerOptions defaults;
  const double bound = ContinuousKiBound(ControllerKind::kIntegralAdaptiveAdmittance, defaults.gains.m(2),
                                         defaults.gains.b(2), defaults.gains.k(2), 5000.0);
  const Envelope inside = LinearRun(ControllerKind::kIntegralAdaptiveAdmittance, 0.0005, 0.95 * bound);
  const Envelope outside = LinearRun(ControllerKind::kIntegralAdaptiveAdmittance, 0.0005, 1.05 * bound);
  EXPECT_LT(inside.late, 0.1 * inside.early);
  EXPECT_GT(outside.late, 10.0 * outside.early);
}

TEST(ContactSimulation, DiscreteBoundSeparatesSettlingFromDivergenceAtEightMilliseconds) {
  const ControllerOptions defaults;
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kPositionAdaptive,
                              ControllerKind::kVelocityAdaptive}) {
    const internal::AxisGains gains{defaults.gains.m(2), defaults.gains.b(2), defaults.gains.k(2), 0.0};
    const double bound = DiscreteKiBound(kind, gains, 0.008, PlantModel{});
    const Envelope inside = LinearRun(kind, 0.008, 0.95 * bound);
    const Envelope outside = LinearRun(kind, 0.008, 1.05 * bound);
    EXPECT_LT(inside.late, 0.1 * inside.early) << ControllerName(kind);
    EXPECT_GT(outside.late, 10.0 * outside.early) << ControllerName(kind);
  }
}

TEST(ContactSimulation, DiscreteBoundWithRobotDelayAndLagSeparatesToo) {
  const ControllerOptions defaults;
  PlantModel plant;
  plant.robot_delay_cycles = 2;
  plant.robot_lag = 0.01;
  const internal::AxisGains gains{defaults.gains.m(2), defaults.gains.b(2), defaults.gains.k(2), 0.0};
  const double bound = DiscreteKiBound(ControllerKind::kIntegralAdaptiveAdmittance, gains, 0.008, plant);
  for (double factor : {0.95, 1.05}) {
    ControllerOptions controller;
    controller.gains.ki(2) = factor * bound;
    controller.protection.enabled = false;
    controller.enforce_stability_bound = false;
    SimulationOptions options = Quiet();
    options.environment.bonded = true;
    options.robot.delay_cycles = 2;
    options.robot.lag = 0.01;
    const auto log = PressOnPlane(controller, options, -0.002, 60.0, [](double) { return 10.0; });
    const std::size_t n = log.size();
    const double early = MaxAbsError(log, n / 10, n / 5), late = MaxAbsError(log, n - n / 10, n);
    if (factor < 1.0) {
      EXPECT_LT(late, 0.1 * early);
    } else {
      EXPECT_GT(late, 10.0 * early);
    }
  }
}

TEST(ContactSimulation, NaNAndStaleReadingsRetractWithinOneTick) {
  for (const bool nan : {true, false}) {
    ControllerOptions controller;
    SimulationOptions options;
    if (nan) {
      options.sensor.nan_from = 1.0;
    } else {
      options.sensor.stale_from = 1.0;
    }
    PlaneSurface plane({0.0, 0.0, -0.001}, {0.0, 0.0, 1.0});
    ContactSimulation simulation(plane, controller, options);
    ToolReference reference;
    std::vector<SimulationTick> log;
    for (int n = 0; n < 250; ++n) log.push_back(simulation.Step(reference));
    // The fault starts at the first tick with t >= 1.0 (NaN) or when the last fresh reading
    // (the tick before 1.0) gets older than max_reading_age (stale).
    const double period = controller.period;
    const double last_fresh = (std::ceil(1.0 / period - 1e-9) - 1.0) * period;
    std::size_t first = 0;
    while (nan ? log[first].t < 1.0 - 1e-9 : log[first].t - last_fresh <= controller.protection.max_reading_age) {
      EXPECT_FALSE(IsRetract(log[first].status)) << first;
      ++first;
    }
    EXPECT_EQ(log[first].status, nan ? ControlStatus::kRetractNaN : ControlStatus::kRetractStale);
    EXPECT_GT(log[first].commanded.z(), log[first - 1].commanded.z());  // away from the surface this tick
    EXPECT_LT(log[first + 1].f_true, log[first].f_true);               // and the press eases the next
    EXPECT_NEAR(log.back().f_true, 0.0, 1e-12);                          // clear of the surface in the end
  }
}

TEST(ContactSimulation, StepAndResetAreRepeatable) {
  ControllerOptions controller;
  SimulationOptions options;
  SphereSurface ball({0.0, 0.0, -0.1}, 0.1);
  ContactSimulation simulation(ball, controller, options);
  ToolReference reference;
  std::vector<double> first;
  for (int n = 0; n < 200; ++n) first.push_back(simulation.Step(reference).f_measured);
  simulation.Reset(Eigen::Vector3d::Zero());
  for (int n = 0; n < 200; ++n) EXPECT_EQ(simulation.Step(reference).f_measured, first[static_cast<std::size_t>(n)]);
}

// The reference a planner would give on a dome: on the sphere of the true surface plus a
// planning error (1 mm too high and a +/-0.3 mm ripple of 6 cm wavelength), sliding at 5 cm/s
// after a 1 s hold.
std::vector<SimulationTick> SlideOverDome(const ContactSurface& truth, ControllerKind kind, double friction) {
  const double radius = 0.15;
  const Eigen::Vector3d center(0.0, 0.0, -radius);
  ControllerOptions controller;
  controller.kind = kind;
  SimulationOptions options;  // T = 8 ms, noise 0.3 N, k_e = 5000 N/m
  options.environment.friction = friction;
  options.sensor.seed = 11;
  ContactSimulation simulation(truth, controller, options);
  const double speed = 0.05;
  const double start = -0.4;
  const double duration = 1.0 + 0.8 * radius / speed;
  std::vector<SimulationTick> log;
  for (double t = 0.0; t < duration; t += controller.period) {
    const double angle = start + std::max(0.0, t - 1.0) * speed / radius;
    const double arc = (angle - start) * radius;
    const Eigen::Vector3d normal(std::sin(angle), 0.0, std::cos(angle));
    const double error = 0.001 + 0.0003 * std::sin(2.0 * M_PI * arc / 0.06);
    ToolReference reference;
    reference.position = center + (radius + error) * normal;
    reference.normal = normal;
    reference.desired_force = 10.0;
    log.push_back(simulation.Step(reference));
  }
  return log;
}

void ExpectPaperBand(const std::vector<SimulationTick>& log, const ForceMetrics& metrics, const std::string& what) {
  ASSERT_TRUE(metrics.contact) << what;
  for (const auto& s : log) {
    if (s.t >= metrics.contact_time_s + MetricsOptions{}.transient) {
      EXPECT_NEAR(s.f_true, 10.0, 1.5) << what << " at t = " << s.t;
    }
  }
  EXPECT_LE(metrics.force_rms_error_N, 0.5) << what;
  EXPECT_LT(metrics.contact_overshoot_N, 2.0) << what;
}

TEST(ContactSimulation, SlidingOverAnAnalyticDomeHoldsThePaperBand) {
  SphereSurface dome({0.0, 0.0, -0.15}, 0.15);
  std::map<ControllerKind, ForceMetrics> metrics;
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kAdmittance,
                              ControllerKind::kPositionAdaptive, ControllerKind::kVelocityAdaptive}) {
    const auto log = SlideOverDome(dome, kind, 0.3);
    metrics[kind] = ComputeForceMetrics(log);
    const ForceMetrics& m = metrics[kind];
    std::printf("[dome, analytic] %-12s mean %.3f N  rms %.3f N  max %.3f N  overshoot %.3f N  settle %.3f s\n",
                std::string(ControllerName(kind)).c_str(), m.force_mean_N, m.force_rms_error_N,
                m.force_max_abs_error_N, m.contact_overshoot_N, m.settle_time_s);
    if (kind == ControllerKind::kIntegralAdaptiveAdmittance) ExpectPaperBand(log, m, "iaac");
  }
  EXPECT_LT(metrics[ControllerKind::kIntegralAdaptiveAdmittance].force_rms_error_N,
            metrics[ControllerKind::kAdmittance].force_rms_error_N);
}

TEST(ContactSimulation, SlidingOverADomeMeshThroughEmbreeHoldsThePaperBand) {
  const TriangleMesh mesh = test::DomeMesh({0.0, 0.0, -0.15}, 0.15, 0.6);
  MeshContactSurface dome(mesh);
  const auto iaac = SlideOverDome(dome, ControllerKind::kIntegralAdaptiveAdmittance, 0.3);
  const ForceMetrics m = ComputeForceMetrics(iaac);
  std::printf("[dome, mesh] iaac mean %.3f N  rms %.3f N  max %.3f N  overshoot %.3f N\n", m.force_mean_N,
              m.force_rms_error_N, m.force_max_abs_error_N, m.contact_overshoot_N);
  ExpectPaperBand(iaac, m, "iaac on the mesh");
  const ForceMetrics plain = ComputeForceMetrics(SlideOverDome(dome, ControllerKind::kAdmittance, 0.3));
  EXPECT_LT(m.force_rms_error_N, plain.force_rms_error_N);
}

TEST(ContactSimulation, MeshSurfaceAgreesWithTheAnalyticSphere) {
  const TriangleMesh mesh = test::DomeMesh({0.0, 0.0, -0.15}, 0.15, 0.6);
  MeshContactSurface mesh_dome(mesh);
  SphereSurface sphere({0.0, 0.0, -0.15}, 0.15);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> angle(-0.5, 0.5), offset(-0.004, 0.004);
  for (int i = 0; i < 200; ++i) {
    const double a = angle(rng), b = angle(rng) * 0.5;
    const Eigen::Vector3d n(std::sin(a) * std::cos(b), std::sin(b), std::cos(a) * std::cos(b));
    const Eigen::Vector3d p = Eigen::Vector3d(0.0, 0.0, -0.15) + (0.15 + offset(rng)) * n.normalized();
    const SurfaceQuery q = mesh_dome.Query(p), r = sphere.Query(p);
    ASSERT_TRUE(q.found);
    EXPECT_NEAR(q.signed_distance, r.signed_distance, 2e-5);  // chord error of the tessellation
    EXPECT_GT(q.normal.dot(r.normal), 0.999);
  }
  EXPECT_FALSE(mesh_dome.Query({0.0, 0.0, 0.5}).found);
}

TEST(ContactSimulation, BundledMirrorCaptureIfPresent) {
  const auto truth = glide::test::SourceDir() / "datasets" / "mirror" / "truth.ply";
  if (!std::filesystem::exists(truth)) GTEST_SKIP() << "datasets/mirror/truth.ply is not there yet";
  const TriangleMesh mesh = ReadMeshPly(truth);
  MeshContactSurface surface(mesh);
  // Slide across the middle of the mirror along x at 5 cm/s, the reference 1 mm above the
  // true surface (found by a downward ray), pressing 10 N.
  const Eigen::Vector3d lo = mesh.vertices.rowwise().minCoeff(), hi = mesh.vertices.rowwise().maxCoeff();
  const Eigen::Vector3d mid = 0.5 * (lo + hi);
  std::map<ControllerKind, ForceMetrics> results;
  for (ControllerKind kind : {ControllerKind::kIntegralAdaptiveAdmittance, ControllerKind::kAdmittance,
                              ControllerKind::kPositionAdaptive, ControllerKind::kVelocityAdaptive}) {
    ControllerOptions controller;
    controller.kind = kind;
    SimulationOptions options;  // T = 8 ms, noise 0.3 N, k_e = 5000 N/m
    ContactSimulation simulation(surface, controller, options);
    std::vector<SimulationTick> log;
    const double length = 0.6 * (hi.x() - lo.x());
    const double duration = 1.0 + length / 0.05;
    for (double t = 0.0; t < duration; t += controller.period) {
      const double x = mid.x() - 0.5 * length + std::max(0.0, t - 1.0) * 0.05;
      const Eigen::Vector3d probe(x, mid.y(), mid.z());
      const SurfaceQuery q = surface.Query(probe);
      ToolReference reference;
      reference.normal = q.found ? q.normal : Eigen::Vector3d::UnitZ();
      const double depth = q.found ? q.signed_distance : 0.0;
      reference.position = probe - depth * reference.normal + 0.001 * reference.normal;  // 1 mm high
      log.push_back(simulation.Step(reference));
    }
    const ForceMetrics m = ComputeForceMetrics(log);
    results[kind] = m;
    std::printf("[mirror] %-12s mean %.3f N  rms %.3f N  max %.3f N  overshoot %.3f N\n",
                std::string(ControllerName(kind)).c_str(), m.force_mean_N, m.force_rms_error_N,
                m.force_max_abs_error_N, m.contact_overshoot_N);
    if (kind == ControllerKind::kIntegralAdaptiveAdmittance) ExpectPaperBand(log, m, "iaac on the mirror");
  }
  EXPECT_LT(results[ControllerKind::kIntegralAdaptiveAdmittance].force_rms_error_N,
            results[ControllerKind::kAdmittance].force_rms_error_N);
}

TEST(ContactSimulation, ReplayRejectsBadTrajectories) {
  PlaneSurface plane({0.0, 0.0, 0.0}, {0.0, 0.0, 1.0});
  std::vector<TrajectorySample> trajectory(3);
  for (int i = 0; i < 3; ++i) trajectory[static_cast<std::size_t>(i)].t = 0.1 * i;
  EXPECT_NO_THROW(ReplayTrajectory(trajectory, plane, ControllerOptions{}, SimulationOptions{}, 10.0, 0.0));
  trajectory[1].x.y() = std::nan("");
  EXPECT_THROW(ReplayTrajectory(trajectory, plane, ControllerOptions{}, SimulationOptions{}, 10.0, 0.0), InputError);
  trajectory[1].x.y() = 0.0;
  trajectory[2].t = 0.05;
  EXPECT_THROW(ReplayTrajectory(trajectory, plane, ControllerOptions{}, SimulationOptions{}, 10.0, 0.0), InputError);
  trajectory.resize(1);
  EXPECT_THROW(ReplayTrajectory(trajectory, plane, ControllerOptions{}, SimulationOptions{}, 10.0, 0.0), InputError);
}

// The controller with its feed scale held at 1: the replay's clock is the wall clock.
ControllerOptions FixedClock() {
  ControllerOptions controller;
  controller.contact.unresolved_slope = 0.0;
  return controller;
}

TEST(ContactSimulation, ReplayResamplesAtThePeriod) {
  PlaneSurface plane({0.0, 0.0, -0.001}, {0.0, 0.0, 1.0});
  std::vector<TrajectorySample> trajectory(2);
  trajectory[1].t = 2.0;
  trajectory[1].x = Eigen::Vector3d(0.1, 0.0, 0.0);
  const auto log = ReplayTrajectory(trajectory, plane, FixedClock(), SimulationOptions{}, 10.0, 0.0);
  ASSERT_EQ(log.size(), 251u);
  EXPECT_NEAR(log[125].reference.x(), 0.05, 1e-12);
  EXPECT_NEAR(log.back().t, 2.0, 1e-9);
  const ForceMetrics m = ComputeForceMetrics(log);
  EXPECT_NEAR(m.force_mean_N, 10.0, 0.1);
}

// A made-up log at T = `period`: no contact for `free` ticks, then a true force 0.5 N above F_d = 10 N.
std::vector<SimulationTick> LogWithContactAt(std::size_t free, std::size_t total, double period) {
  std::vector<SimulationTick> log(total);
  for (std::size_t i = 0; i < total; ++i) {
    log[i].t = static_cast<double>(i) * period;
    log[i].f_desired = 10.0;
    log[i].f_true = i < free ? 0.0 : 10.5;
  }
  return log;
}

TEST(ForceMetrics, NoSampleAfterTheTransientGivesNaNStatisticsWithCountZero) {
  // Contact at tick 100 (0.8 s), the log ends 0.4 s later: inside the 0.5 s transient.
  const auto log = LogWithContactAt(100, 150, 0.008);
  const ForceMetrics m = ComputeForceMetrics(log);
  ASSERT_TRUE(m.contact);
  EXPECT_EQ(m.ticks, 150u);
  EXPECT_EQ(m.contact_samples, 50u);
  EXPECT_EQ(m.samples, 0u);
  EXPECT_FALSE(m.HasSteadyState());
  EXPECT_TRUE(std::isnan(m.force_mean_N));
  EXPECT_TRUE(std::isnan(m.force_rms_error_N));
  EXPECT_TRUE(std::isnan(m.force_max_abs_error_N));
  // Over the ticks in contact, which exist:
  EXPECT_NEAR(m.contact_overshoot_N, 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(m.settle_time_s, 0.0);
  EXPECT_NE(NullMetricsReason(m).find("no samples after the transient"), std::string::npos) << NullMetricsReason(m);

  // JSON: the statistics are null, every count is there.
  const nlohmann::json json = nlohmann::json::parse(MetricsJson(m).dump());
  for (const char* key : {"force_mean_N", "force_rms_error_N", "force_max_abs_error_N"}) {
    EXPECT_TRUE(json[key].is_null()) << key << ": " << json[key];
  }
  EXPECT_EQ(json["samples"], 0);
  EXPECT_EQ(json["contact_samples"], 50);
  EXPECT_EQ(json["ticks"], 150);
}

TEST(ForceMetrics, NoContactGivesNaNForEveryStatisticFromContactOn) {
  const auto log = LogWithContactAt(200, 200, 0.008);
  const ForceMetrics m = ComputeForceMetrics(log);
  EXPECT_FALSE(m.contact);
  EXPECT_EQ(m.ticks, 200u);
  EXPECT_EQ(m.contact_samples, 0u);
  EXPECT_EQ(m.samples, 0u);
  for (double value : {m.contact_time_s, m.contact_overshoot_N, m.settle_time_s, m.force_mean_N, m.force_rms_error_N,
                       m.force_max_abs_error_N}) {
    EXPECT_TRUE(std::isnan(value)) << value;
  }
  EXPECT_NE(NullMetricsReason(m).find("no contact"), std::string::npos) << NullMetricsReason(m);
  const nlohmann::json json = nlohmann::json::parse(MetricsJson(m).dump());
  EXPECT_TRUE(json["contact_time_s"].is_null());
  EXPECT_TRUE(json["contact_overshoot_N"].is_null());
}

TEST(ForceMetrics, EachStatisticCountsTheTicksItIsOver) {
  // Contact at tick 50 (0.4 s); the transient ends at 0.9 s, tick 112.5 -> from tick 113.
  const auto log = LogWithContactAt(50, 300, 0.008);
  const ForceMetrics m = ComputeForceMetrics(log);
  EXPECT_EQ(m.ticks, 300u);
  EXPECT_EQ(m.contact_samples, 250u);
  EXPECT_EQ(m.samples, 300u - 113u);
  EXPECT_TRUE(m.HasSteadyState());
  EXPECT_TRUE(NullMetricsReason(m).empty());
  EXPECT_NEAR(m.force_mean_N, 10.5, 1e-12);
  EXPECT_NEAR(m.force_rms_error_N, 0.5, 1e-12);
  EXPECT_NEAR(m.force_max_abs_error_N, 0.5, 1e-12);
}

TEST(ContactSimulation, ReplayHoldsAtTheLastPointForTheHoldTime) {
  // Two samples 1 s apart over a plane 1 mm below the path: 126 ticks of trajectory, then
  // a 2 s hold is 250 more at the last sample's position.
  PlaneSurface plane({0.0, 0.0, -0.001}, {0.0, 0.0, 1.0});
  std::vector<TrajectorySample> trajectory(2);
  trajectory[1].t = 1.0;
  trajectory[1].x = Eigen::Vector3d(0.05, 0.0, 0.0);
  const auto log = ReplayTrajectory(trajectory, plane, FixedClock(), SimulationOptions{}, 10.0, 2.0);
  ASSERT_EQ(log.size(), 126u + 250u);
  for (std::size_t i = 126; i < log.size(); ++i) {
    ASSERT_EQ(log[i].reference, trajectory[1].x) << i;
    ASSERT_NEAR(log[i].t, 1.0 + 0.008 * static_cast<double>(i - 125), 1e-9) << i;
  }
  const ForceMetrics m = ComputeForceMetrics(log);
  EXPECT_GE(m.samples, 250u);
  EXPECT_NEAR(m.force_mean_N, 10.0, 0.1);

  const auto no_hold = ReplayTrajectory(trajectory, plane, FixedClock(), SimulationOptions{}, 10.0, 0.0);
  EXPECT_EQ(no_hold.size(), 126u);
  for (std::size_t i = 0; i < no_hold.size(); ++i) EXPECT_EQ(no_hold[i].f_true, log[i].f_true) << i;
}

TEST(ContactSimulation, HoldTimeMustBeFiniteAndNonNegative) {
  EXPECT_NO_THROW(ValidateHold(0.0, "--hold"));
  EXPECT_NO_THROW(ValidateHold(2.0, "--hold"));
  for (double bad : {-0.1, std::nan(""), HUGE_VAL, -HUGE_VAL}) {
    try {
      ValidateHold(bad, "--hold");
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--hold"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(HoldTicks(0.0, 0.008), 0u);
  EXPECT_EQ(HoldTicks(2.0, 0.008), 250u);
  EXPECT_EQ(HoldTicks(0.001, 0.008), 1u);
}

}  // namespace
}  // namespace glide::control
