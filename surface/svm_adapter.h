#pragma once
// One epsilon-SVR fit with a Gaussian kernel through libsvm's C API, and libsvm's own
// predictor on a fitted level. libsvm's types stay in svm_adapter.cc and
// svm_adapter_internal.h. libsvm reports through one global print function: the first fit installs glide's
// (per-thread capture of the solver's iteration count) once per process, so fits on several threads at once each
// count their own iterations; a fit asked for its TrainCost throws Error if another has replaced it since.

#include <Eigen/Core>
#include <chrono>
#include <cstddef>
#include <memory>

#include "surface/distance_field.h"
#include "surface/training_set.h"

namespace glide {

struct SvrParameters {
  double sigma = 0.2;     // [m] Gaussian kernel width; lambda = 1 / (2 sigma^2)
  double C = 100.0;       // [-] penalty
  double epsilon = 0.01;  // [m] half-width of the insensitive tube
};

/// What one libsvm fit cost: solver iterations (parsed from libsvm's own report) and
/// work = iterations x training samples, a machine-independent measure of its time.
struct TrainCost {
  long long iterations = 0;
  double work = 0.0;
};

/// One libsvm epsilon-SVR fit on a training set. @throws InputError on bad parameters, Error as said above.
DistanceField TrainField(const TrainingSet& set, const SvrParameters& params, double solver_tolerance = 1e-3,
                         TrainCost* cost = nullptr);

namespace internal {

/// One libsvm epsilon-SVR RBF fit of labels y (S) at positions x (3 x S), S >= 2.
/// @throws InputError on bad parameters, a tolerance <= 0 or sizes that disagree; Error as TrainField.
FieldLevel TrainLevel(const Eigen::Matrix3Xd& x, const Eigen::VectorXd& y, const SvrParameters& params,
                      double solver_tolerance, TrainCost* cost);

/// The floating-point mode of a fit, held for the object's lifetime. The Gaussian kernel of
/// far-apart samples underflows into denormals, and whether those are flushed to zero (MXCSR
/// FTZ/DAZ, per thread; Embree queries run with it on, see io/floating_point.h) changes libsvm's
/// iterations and so the model. Every fit and its validation run with flushing on, whatever
/// the caller's thread had; the caller's mode is restored on destruction.
class FixedFloatingPointMode {
 public:
  FixedFloatingPointMode() noexcept;
  ~FixedFloatingPointMode();
  FixedFloatingPointMode(const FixedFloatingPointMode&) = delete;
  FixedFloatingPointMode& operator=(const FixedFloatingPointMode&) = delete;

 private:
  unsigned saved_ = 0;
};

/// [s] wall-clock time since `since`. Times are reported but decide nothing: budgets count
/// libsvm's solver iterations, which are the same on every run for the same input.
double SecondsSince(std::chrono::steady_clock::time_point since);

/// libsvm's svm_predict, on a model built from one level's support vectors, coefficients and
/// b (for tests and benchmarks). @throws InputError when the field has no such level.
class LibsvmModel {
 public:
  explicit LibsvmModel(const DistanceField& field, std::size_t level = 0);
  ~LibsvmModel();
  LibsvmModel(LibsvmModel&&) noexcept;
  LibsvmModel& operator=(LibsvmModel&&) noexcept;
  LibsvmModel(const LibsvmModel&) = delete;
  LibsvmModel& operator=(const LibsvmModel&) = delete;
  [[nodiscard]] double Predict(const Eigen::Vector3d& x) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace internal
}  // namespace glide
