#include "control/stability.h"

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include "io/error.h"

namespace glide::control {

namespace {

constexpr int kE = 0;         // compliant offset e [m]
constexpr int kV = 1;         // e' [m/s]
constexpr int kI = 2;         // integral of the force error [N s]
constexpr int kPrev = 3;      // previous force error [N]
constexpr int kP = 4;         // robot position along the axis [m]
constexpr int kDelay0 = 5;    // commands of 1 .. d ticks ago [m]

// One closed-loop tick of the linearised loop (deviations from the equilibrium: F_d, X_d
// and the surface position are inputs and drop out).
Eigen::VectorXd LoopTick(ControllerKind kind, const internal::AxisGains& gains, double period, const PlantModel& plant,
                         const Eigen::VectorXd& z) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const int d = plant.robot_delay_cycles;
  const double alpha = plant.robot_lag > 0.0 ? std::exp(-period / plant.robot_lag) : 0.0;
  Eigen::VectorXd next = Eigen::VectorXd::Zero(z.size());
  // The robot moves toward the command issued d ticks before the latest one.
  const double target = d == 0 ? z(kE) : z(kDelay0 + d - 1);
  const double position = alpha * z(kP) + (1.0 - alpha) * target;
  const double force = plant.environment_stiffness * position;  // bonded spring: linear both ways
  internal::AxisLawState s{z(kE), z(kV), z(kI), z(kPrev)};
  internal::AdvanceAxis(kind, gains, period, -force, /*integrate=*/true, kInf, -kInf, kInf, &s);
  next(kE) = s.offset;
  next(kV) = s.velocity;
  next(kI) = s.integral;
  next(kPrev) = s.previous_error;
  next(kP) = position;
  if (d > 0) {
    next(kDelay0) = z(kE);
    for (int j = 1; j < d; ++j) next(kDelay0 + j) = z(kDelay0 + j - 1);
  }
  return next;
}

double SpectralRadius(const Eigen::MatrixXd& a) {
  if (a.size() == 0) return 0.0;
  const Eigen::VectorXcd eigenvalues = a.eigenvalues();
  return eigenvalues.cwiseAbs().maxCoeff();
}

}  // namespace

void ValidatePlant(const PlantModel& plant) {
  if (!std::isfinite(plant.environment_stiffness) || plant.environment_stiffness <= 0.0) {
    throw InputError(
        fmt::format("plant: environment stiffness k_e = {} N/m must be > 0 and finite", plant.environment_stiffness));
  }
  if (!std::isfinite(plant.robot_lag) || plant.robot_lag < 0.0) {
    throw InputError(fmt::format("plant: robot lag = {} s must be >= 0 and finite", plant.robot_lag));
  }
  if (plant.robot_delay_cycles < 0 || plant.robot_delay_cycles > 100) {
    throw InputError(fmt::format("plant: robot delay = {} cycles must be in [0, 100]", plant.robot_delay_cycles));
  }
  if (!(std::isfinite(plant.stiffness_min) && std::isfinite(plant.stiffness_max) && plant.stiffness_min > 0.0 &&
        plant.stiffness_min <= plant.stiffness_max)) {
    throw InputError(fmt::format("plant: stiffness range [{}, {}] N/m must satisfy 0 < min <= max, both finite",
                                 plant.stiffness_min, plant.stiffness_max));
  }
}

double ScheduledDamping(double m, double k, double damping_ratio, double stiffness) {
  return 2.0 * damping_ratio * std::sqrt(m * (k + stiffness));
}

double ContinuousKiBound(ControllerKind kind, double m, double b, double k, double environment_stiffness) {
  if (kind == ControllerKind::kVelocityAdaptive) return b / m;
  return b * (k + environment_stiffness) / (m * environment_stiffness);
}

Eigen::MatrixXd DiscreteClosedLoopMatrix(ControllerKind kind, const internal::AxisGains& gains, double period,
                                         const PlantModel& plant) {
  const int n = kDelay0 + plant.robot_delay_cycles;
  Eigen::MatrixXd a(n, n);
  for (int j = 0; j < n; ++j) a.col(j) = LoopTick(kind, gains, period, plant, Eigen::VectorXd::Unit(n, j));
  return a;
}

double DiscreteSpectralRadius(ControllerKind kind, const internal::AxisGains& gains, double period,
                              const PlantModel& plant) {
  const Eigen::MatrixXd a = DiscreteClosedLoopMatrix(kind, gains, period, plant);
  if (kind != ControllerKind::kAdmittance && gains.ki > 0.0) return SpectralRadius(a);
  // Without an integral term the integral state is not fed back (an eigenvalue 1 that no
  // output sees): drop it.
  const int n = static_cast<int>(a.rows());
  std::vector<int> keep;
  for (int i = 0; i < n; ++i) {
    if (i != kI) keep.push_back(i);
  }
  Eigen::MatrixXd reduced(keep.size(), keep.size());
  for (std::size_t r = 0; r < keep.size(); ++r) {
    for (std::size_t c = 0; c < keep.size(); ++c) reduced(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = a(keep[r], keep[c]);
  }
  return SpectralRadius(reduced);
}

double DiscreteKiBound(ControllerKind kind, const internal::AxisGains& gains, double period,
                       const PlantModel& plant) {
  if (kind == ControllerKind::kAdmittance) kind = ControllerKind::kIntegralAdaptiveAdmittance;
  auto radius = [&](double ki) {
    internal::AxisGains g = gains;
    g.ki = ki;
    return DiscreteSpectralRadius(kind, g, period, plant);
  };
  const double scale = ContinuousKiBound(kind, gains.m, gains.b, gains.k, plant.environment_stiffness);
  double stable = scale * 1e-6;
  if (!(radius(stable) < 1.0)) return 0.0;
  // Scan upward for the first unstable k_i (the radius need not be monotonic far out, so
  // the first crossing is what counts), then bisect.
  double unstable = 0.0;
  constexpr int kSteps = 200;
  for (double top = scale; top < scale * 1e4 && unstable == 0.0; top *= 4.0) {
    const double from = stable;
    for (int i = 1; i <= kSteps; ++i) {
      const double ki = from + (top - from) * i / kSteps;
      if (radius(ki) < 1.0) {
        stable = ki;
      } else {
        unstable = ki;
        break;
      }
    }
  }
  if (unstable == 0.0) return std::numeric_limits<double>::infinity();
  while (unstable - stable > 1e-9 * unstable) {
    const double mid = 0.5 * (stable + unstable);
    (radius(mid) < 1.0 ? stable : unstable) = mid;
  }
  return stable;
}

StabilityReport AnalyzeAxisStability(ControllerKind kind, const internal::AxisGains& gains, double period,
                                     const PlantModel& plant) {
  ValidatePlant(plant);
  StabilityReport report;
  report.continuous_bound_ki = ContinuousKiBound(kind, gains.m, gains.b, gains.k, plant.environment_stiffness);
  report.discrete_bound_ki = DiscreteKiBound(kind, gains, period, plant);
  report.spectral_radius = DiscreteSpectralRadius(kind, gains, period, plant);
  const double ki = kind == ControllerKind::kAdmittance ? 0.0 : gains.ki;
  report.stable = report.spectral_radius < 1.0 &&
                  (ki == 0.0 || (ki < report.discrete_bound_ki && ki < report.continuous_bound_ki));
  return report;
}

RangeStabilityReport AnalyzeStiffnessRange(ControllerKind kind, const internal::AxisGains& gains, double period,
                                           const PlantModel& plant, const ContactOptions& contact) {
  ValidatePlant(plant);
  constexpr int kGrid = 9;  // log-spaced stiffnesses over the range, both ends included
  std::vector<double> stiffnesses;
  for (int i = 0; i < kGrid; ++i) {
    const double s = static_cast<double>(i) / (kGrid - 1);
    stiffnesses.push_back(plant.stiffness_min * std::pow(plant.stiffness_max / plant.stiffness_min, s));
  }
  RangeStabilityReport out;
  out.stable = true;
  out.report.spectral_radius = -1.0;
  for (double stiffness : stiffnesses) {
    // The damping as scheduled once the estimate has converged, and at its prior (the
    // range's top) before contact and early in the rise.
    for (double estimate : {stiffness, plant.stiffness_max}) {
      PlantModel at = plant;
      at.environment_stiffness = stiffness;
      internal::AxisGains g = gains;
      g.b = ScheduledDamping(gains.m, gains.k, contact.damping_ratio, estimate);
      const StabilityReport report = AnalyzeAxisStability(kind, g, period, at);
      const bool worse = !report.stable || report.spectral_radius > out.report.spectral_radius;
      if (out.stable && worse) {
        out.report = report;
        out.stiffness = stiffness;
        out.estimate = estimate;
        out.damping = g.b;
        out.stable = report.stable;
      }
    }
  }
  return out;
}

StabilityReport AnalyzeStability(const ControllerOptions& options) {
  const internal::AxisGains gains{options.gains.m(2), options.gains.b(2), options.gains.k(2), options.gains.ki(2)};
  if (options.protection.enabled && options.contact.enabled) {
    return AnalyzeStiffnessRange(options.kind, gains, options.period, options.plant, options.contact).report;
  }
  return AnalyzeAxisStability(options.kind, gains, options.period, options.plant);
}

}  // namespace glide::control
