// Held-out validation of a fitted distance field.

#include "surface/field_validation.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <vector>

#include "surface/svm_adapter.h"

namespace glide {
namespace {

constexpr double kAllProbes[] = {-0.01, -0.005, 0.0, 0.005, 0.01};  // [m]
constexpr double kOutsideProbes[] = {0.0, 0.005, 0.01};             // [m] see ValidateOutside

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

template <std::size_t N>
ValidationError ValidateAt(const DistanceField& field, const TrainingSet& set, const double (&kProbes)[N]) {
  const internal::FixedFloatingPointMode fp_mode;
  ValidationError v;
  double sum2 = 0.0;
  Eigen::Index ok = 0;
  std::vector<double> angles;
  angles.reserve(static_cast<std::size_t>(set.validation_points.cols()));
  for (Eigen::Index j = 0; j < set.validation_points.cols(); ++j) {
    const Eigen::Vector3d p = set.validation_points.col(j);
    const Eigen::Vector3d n = set.validation_normals.col(j);
    for (double t : kProbes) {
      const FieldSample s = field.Evaluate(p + t * n);
      const double e = s.gamma - t;
      sum2 += e * e;
      v.max_abs_m = std::max(v.max_abs_m, std::abs(e));
      ++v.probes;
      if (s.status == FieldStatus::kOk) ++ok;
      if (t == 0.0) {
        angles.push_back(std::acos(std::clamp(s.normal.dot(n), -1.0, 1.0)) * 180.0 / std::numbers::pi);
      }
    }
  }
  if (v.probes > 0) {
    v.rms_m = std::sqrt(sum2 / static_cast<double>(v.probes));
    v.trusted_fraction = static_cast<double>(ok) / static_cast<double>(v.probes);
  }
  v.normal_p95_deg = Percentile(angles, 0.95);
  double a2 = 0.0;
  for (double a : angles) a2 += a * a;
  if (!angles.empty()) v.normal_rms_deg = std::sqrt(a2 / static_cast<double>(angles.size()));
  return v;
}

}  // namespace

ValidationError Validate(const DistanceField& field, const TrainingSet& set) {
  return ValidateAt(field, set, kAllProbes);
}

namespace internal {
ValidationError ValidateOutside(const DistanceField& field, const TrainingSet& set) {
  return ValidateAt(field, set, kOutsideProbes);
}
}  // namespace internal

double ValidationScore(const ValidationError& v) {
  constexpr double kDistanceTarget = 0.001;  // [m] target RMS distance error of probes within 1 cm of the surface
  constexpr double kAngleTarget = 5.0;       // [deg] target 95th percentile of the normal angle
  return (v.rms_m / kDistanceTarget) * (v.rms_m / kDistanceTarget) +
         (v.normal_rms_deg / kAngleTarget) * (v.normal_rms_deg / kAngleTarget);
}

}  // namespace glide
