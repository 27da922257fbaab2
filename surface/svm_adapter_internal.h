#pragma once
// Conversions between libsvm's model type and glide's field levels, for svm_adapter.cc and
// the tests that train with libsvm directly. Internal: no public header includes this one.

#include <libsvm/svm.h>

#include "surface/distance_field.h"

namespace glide::internal {

/// Installs glide's print function in libsvm: nothing is printed, and each thread's fits
/// capture their own solver's iteration count (TrainCost). The first fit does it, once per
/// process. libsvm's print function is one unsynchronised global that every svm_train reads:
/// code that installs another must call this to restore glide's before the next fit that
/// reports its cost, and neither may run while any fit runs.
void RouteLibsvmOutput();

/// The level of a trained libsvm epsilon-SVR RBF model (Gamma = sum sv_coef K + b, b = -rho).
/// `sigma` must be the one the model was trained with (gamma = 1 / (2 sigma^2)).
FieldLevel LevelFromLibsvmModel(const svm_model& model, double sigma);

/// The one-level field of such a model.
DistanceField FieldFromLibsvmModel(const svm_model& model, double sigma, const TrustedRegion& region);

}  // namespace glide::internal
