#pragma once
// The learned distance-to-surface field Gamma(x) of the paper's Section 2.2
// (docs/method.md section 1): Gamma(x) = sum_i a_i exp(-lambda |x - x_i|^2) + b,
// grad Gamma(x) = sum_i a_i (-2 lambda) exp(-lambda |x - x_i|^2) (x - x_i)   (Eq. 11-12).
// Positions in the base frame [m]; Gamma > 0 above the surface; n = grad Gamma / |grad Gamma| outward.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace glide {

enum class FieldStatus : std::uint8_t {
  kOk = 0,
  kOutsideTrustedRegion = 1,  // x is outside the data's footprint / above the far-field shell
  kWeakGradient = 2,          // |grad Gamma| below threshold: the normal has no reliable direction
};

struct FieldSample {
  double gamma = 0.0;                                // [m]
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  // [m/m]
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // unit; meaningful when status == kOk
  FieldStatus status = FieldStatus::kOk;
};

/// Where the field can be trusted: an oriented box around the training data (the data's
/// footprint, from below the surface up to the far-field shell).
struct TrustedRegion {
  Eigen::Matrix3d R_base_box = Eigen::Matrix3d::Identity();  // box axes as columns
  Eigen::Vector3d center = Eigen::Vector3d::Zero();          // [m]
  Eigen::Vector3d half_extent = Eigen::Vector3d::Zero();     // [m]
  double min_gradient_norm = 0.05;                           // below: kWeakGradient
};

class DistanceField {
 public:
  DistanceField() = default;
  /// support_vectors 3 x N [m], coefficients N (a_i = alpha_i - alpha_i*), sigma [m], b [m].
  /// @throws InputError on mismatched sizes, non-finite numbers, sigma <= 0.
  DistanceField(Eigen::Matrix3Xd support_vectors, Eigen::VectorXd coefficients, double sigma, double b,
                TrustedRegion region);

  /// Gamma, gradient, normal and status at x. Allocates nothing.
  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept;
  /// Gamma alone.
  [[nodiscard]] double Gamma(const Eigen::Vector3d& x) const noexcept;
  /// Batch: x 3 x M; outputs resized to M.
  void EvaluateBatch(const Eigen::Matrix3Xd& x, std::vector<FieldSample>& out) const;

  /// Double-precision reference evaluation (one SV at a time), for tests.
  [[nodiscard]] FieldSample EvaluateReference(const Eigen::Vector3d& x) const noexcept;

  [[nodiscard]] bool InTrustedRegion(const Eigen::Vector3d& x) const noexcept;

  [[nodiscard]] const Eigen::Matrix3Xd& support_vectors() const { return support_vectors_; }
  [[nodiscard]] const Eigen::VectorXd& coefficients() const { return coefficients_; }
  [[nodiscard]] double sigma() const { return sigma_; }
  [[nodiscard]] double b() const { return b_; }
  [[nodiscard]] const TrustedRegion& trusted_region() const { return region_; }
  [[nodiscard]] Eigen::Index size() const { return coefficients_.size(); }
  /// lambda = 1 / (2 sigma^2) [1/m^2], the kernel's exponent scale.
  [[nodiscard]] double lambda() const { return lambda_; }
  /// sum_i |a_i| [m]: the scale of the fast path's error bound (|fast - reference| <= 1e-5 of it).
  [[nodiscard]] double sum_abs_coefficients() const { return sum_abs_coefficients_; }

 private:
  Eigen::Matrix3Xd support_vectors_;
  Eigen::VectorXd coefficients_;
  double sigma_ = 1.0;
  double b_ = 0.0;
  TrustedRegion region_;
  double lambda_ = 0.5;
  double sum_abs_coefficients_ = 0.0;
  // Fast path: support vectors relative to origin_ (so float keeps sub-micrometre
  // resolution), structure of arrays [x | y | z | a], each padded_ floats long; padding
  // lanes have a = 0 and contribute nothing.
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::size_t padded_ = 0;
  std::vector<float> soa_;
};

}  // namespace glide
