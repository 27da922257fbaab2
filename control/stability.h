#pragma once
// Stability of the force loop (docs/method.md, section 3; the paper's Eq. 25-29).
//
// Continuous time (the paper's analysis, robot tracking X_c exactly, spring k_e):
//   m s^3 + b s^2 + (k + k_e) s + k_i k_e = 0  is stable iff  0 < k_i < b (k + k_e) / (m k_e)  (Eq. 28).
// Discrete time: the loop that actually runs at period T — the reading at tick n comes
// from the pose commanded at tick n - 1 - d (d = robot dead time in cycles) through the
// robot's first-order lag, and the law is the semi-implicit Euler step of Eq. 20-21 — is a
// linear map z(n+1) = A z(n). It is stable iff the spectral radius of A is below 1; the
// largest stable k_i is found by bisection on that radius. The discrete bound is below the
// continuous one and tends to it as T -> 0.

#include <Eigen/Core>

#include "control/controller.h"

namespace glide::control {

/// @throws InputError if k_e is not positive and finite, the lag negative, or the delay out of [0, 100].
void ValidatePlant(const PlantModel& plant);

/// Eq. 28 for `kind`: b (k + k_e) / (m k_e) for iaac, admittance and pos-adaptive (its
/// continuous limit is iaac, Eq. 17-19); b / m for vel-adaptive (Eq. 15 has no k). [1/s]
double ContinuousKiBound(ControllerKind kind, double m, double b, double k, double environment_stiffness);

/// The one-tick transition matrix A of one force axis in closed loop with the plant, over
/// the state [e, e', integral, previous error, robot position, d delayed commands]
/// ((5 + d) x (5 + d)). Built by applying internal::AdvanceAxis (the controller's own code)
/// to the basis vectors, so the analysis is of the law that runs. Set-up only (allocates).
Eigen::MatrixXd DiscreteClosedLoopMatrix(ControllerKind kind, const internal::AxisGains& gains, double period,
                                         const PlantModel& plant);

/// Spectral radius of DiscreteClosedLoopMatrix; < 1 is asymptotically stable. For
/// kAdmittance (and k_i = 0) the unused integral state is left out.
double DiscreteSpectralRadius(ControllerKind kind, const internal::AxisGains& gains, double period,
                              const PlantModel& plant);

/// The largest k_i such that every k_i' in (0, k_i) gives a stable discrete loop (gains.ki is
/// ignored), to a relative 1e-9; 0 if the loop is unstable even for k_i -> 0. kAdmittance is
/// analysed as iaac (the bound it would have with an integral term).
double DiscreteKiBound(ControllerKind kind, const internal::AxisGains& gains, double period,
                       const PlantModel& plant);

struct StabilityReport {
  double continuous_bound_ki = 0.0;  // Eq. 28 [1/s]
  double discrete_bound_ki = 0.0;    // at period T with the plant's lag and delay [1/s]
  double spectral_radius = 0.0;      // of the loop with the given k_i
  bool stable = false;               // spectral radius < 1 and (k_i = 0 or below both bounds)
};

/// The full check of one force axis.
StabilityReport AnalyzeAxisStability(ControllerKind kind, const internal::AxisGains& gains, double period,
                                     const PlantModel& plant);

/// The damping the contact schedule gives for an estimated environment stiffness:
/// b = 2 zeta sqrt(m (k + k_hat)) [N s/m] (the contact mode's damping ratio held at zeta).
double ScheduledDamping(double m, double k, double damping_ratio, double stiffness);

/// The check over a stiffness range, for the damping schedule.
struct RangeStabilityReport {
  StabilityReport report;  // at the worst point: the first unstable one, else the largest spectral radius
  double stiffness = 0.0;  // k_e there [N/m]
  double estimate = 0.0;   // the k_hat the damping was scheduled for there [N/m]
  double damping = 0.0;    // that damping b [N s/m]
  bool stable = false;     // stable at every point
};

/// AnalyzeAxisStability over plant.stiffness_min .. stiffness_max (9 log-spaced values),
/// each with the damping scheduled for it (the converged estimate) and for stiffness_max
/// (the estimate's prior, before and early in contact); gains.b is ignored.
RangeStabilityReport AnalyzeStiffnessRange(ControllerKind kind, const internal::AxisGains& gains, double period,
                                           const PlantModel& plant, const ContactOptions& contact);

/// The check of the tool z axis of `options`: over the stiffness range with the contact
/// schedule on, at plant.environment_stiffness with the fixed b otherwise.
StabilityReport AnalyzeStability(const ControllerOptions& options);

}  // namespace glide::control
