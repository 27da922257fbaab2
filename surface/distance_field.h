#pragma once
// The learned distance-to-surface field Gamma(x) of the paper's Section 2.2
// (docs/method.md section 1), a sum over levels l, each one Gaussian-kernel SVR:
// Gamma(x) = sum_l [ sum_i a_li exp(-lambda_l |x - x_li|^2) + b_l ],
// grad Gamma(x) = sum_l sum_i a_li (-2 lambda_l) exp(-lambda_l |x - x_li|^2) (x - x_li)   (Eq. 11-12
// per level). The paper's field is one level; glide's auto preset adds finer levels fitted to
// the residual near the surface (docs/method.md, "Multi-scale field"). A pieced field
// (docs/method.md, "Pieced field") is the max over pieces, each such a sum of levels: piece 0
// everywhere, every further piece only where its gate box holds x.
// Positions in the base frame [m]; Gamma > 0 above the surface; n = grad Gamma / |grad Gamma| outward.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace glide {

enum class FieldStatus : std::uint8_t {
  kOk = 0,
  kOutsideTrustedRegion = 1,  // x is in unknown space (FieldSpace::kUnknown): the field says nothing there
  kWeakGradient = 2,          // |grad Gamma| below threshold: the normal has no reliable direction
};

/// What the data told about a point of space (surface/observed_space.h).
enum class FieldSpace : std::uint8_t {
  kTrusted = 0,  // within the band of surface the data saw: Gamma is a distance there
  kFree = 1,     // seen to be empty (a camera ray crossed it before hitting the surface, or the side a
                 // teaching tool came from): the true distance is > 0, Gamma far from the surface
                 // only a lower bound of it; safe to move through
  kUnknown = 2,  // neither: behind the surface, beyond the silhouette, the band removed with the
                 // table, outside the field's domain. Motion never enters it.
};

/// "trusted", "free", "unknown".
const char* ToString(FieldSpace space);

struct FieldSample {
  double gamma = 0.0;                                // [m]
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  // [m/m]
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // unit; meaningful when status == kOk
  FieldStatus status = FieldStatus::kOk;
  FieldSpace space = FieldSpace::kTrusted;
};

class ObservedSpace;  // surface/observed_space.h

/// The field's domain: an oriented box around the training data (the data's footprint, from
/// below the surface up to the far-field shell). A field with an observed space
/// (DistanceField::SetObservedSpace) is trusted only where that says so; without one (models
/// written before glide recorded what it observed, analytic fields) the whole box is trusted.
struct TrustedRegion {
  Eigen::Matrix3d R_base_box = Eigen::Matrix3d::Identity();  // box axes as columns
  Eigen::Vector3d center = Eigen::Vector3d::Zero();          // [m]
  Eigen::Vector3d half_extent = Eigen::Vector3d::Zero();     // [m]
  double min_gradient_norm = 0.05;                           // below: kWeakGradient
};

/// One level of the field: one epsilon-SVR with its own Gaussian width.
struct FieldLevel {
  Eigen::Matrix3Xd support_vectors;  // 3 x N_l [m]
  Eigen::VectorXd coefficients;      // N_l, a_i = alpha_i - alpha_i*
  double sigma = 1.0;                // [m] kernel width; lambda = 1 / (2 sigma^2)
  double b = 0.0;                    // [m] the level's constant (libsvm's -rho)
};

/// A gated piece of a pieced field: its levels and its gate, the box in which it takes part
/// in the max (in glide's fits the trusted box of the piece's own data).
struct FieldPiece {
  std::vector<FieldLevel> levels;
  TrustedRegion gate;  // min_gradient_norm unused: the field's own (piece 0's) applies
};

class DistanceField {
 public:
  DistanceField() = default;
  /// One level: support_vectors 3 x N [m], coefficients N (a_i = alpha_i - alpha_i*), sigma [m], b [m].
  /// @throws InputError on mismatched sizes, non-finite numbers, sigma <= 0.
  DistanceField(Eigen::Matrix3Xd support_vectors, Eigen::VectorXd coefficients, double sigma, double b,
                TrustedRegion region);
  /// Several levels, summed (the first is the coarsest by convention, not required).
  /// @throws InputError on no level, or any level as above (the message names the level).
  DistanceField(std::vector<FieldLevel> levels, TrustedRegion region);
  /// A pieced field: Gamma(x) = max(Gamma_0(x), max over gated pieces k whose gate holds x of
  /// Gamma_k(x)), Gamma_0 the sum of `levels`; grad Gamma and n are the winning piece's. Right
  /// for a body whose creases between the pieces are convex (the body the intersection of the
  /// pieces' insides, docs/method.md "Pieced field"); a concave crease needs a min, which this
  /// field does not represent (the fit then keeps one piece). The trusted region is `region`
  /// together with every gate. No gated piece: exactly the field above.
  /// @throws InputError as above (the message names the piece), or a gate with non-finite
  /// numbers, a negative half extent or axes that are not orthonormal.
  DistanceField(std::vector<FieldLevel> levels, TrustedRegion region, std::vector<FieldPiece> gated);

  /// Gamma, gradient, normal and status at x. Allocates nothing.
  [[nodiscard]] FieldSample Evaluate(const Eigen::Vector3d& x) const noexcept;
  /// Gamma alone.
  [[nodiscard]] double Gamma(const Eigen::Vector3d& x) const noexcept;
  /// Batch: x 3 x M; outputs resized to M.
  void EvaluateBatch(const Eigen::Matrix3Xd& x, std::vector<FieldSample>& out) const;

  /// Double-precision reference evaluation (one SV at a time, every level and piece), for tests.
  [[nodiscard]] FieldSample EvaluateReference(const Eigen::Vector3d& x) const noexcept;
  /// The reference value of piece 0's level `level` alone (its b included): what libsvm's
  /// svm_predict gives for that level's model. level < level_count().
  [[nodiscard]] double LevelGammaReference(const Eigen::Vector3d& x, std::size_t level) const noexcept;

  /// In the field's domain: piece 0's box or any gate.
  [[nodiscard]] bool InDomain(const Eigen::Vector3d& x) const noexcept;

  /// What the data told about x: with an observed space, its label (unknown outside it or
  /// outside the domain); without one, trusted inside the domain and unknown outside. O(1).
  [[nodiscard]] FieldSpace Space(const Eigen::Vector3d& x) const noexcept;
  /// Attaches what the fit's data observed (shared, immutable; nullptr removes it). Only the
  /// top-level field carries one: gated pieces are classified by the field they belong to.
  void SetObservedSpace(std::shared_ptr<const ObservedSpace> observed) noexcept { observed_ = std::move(observed); }
  /// The observed space, or nullptr.
  [[nodiscard]] const ObservedSpace* observed_space() const noexcept { return observed_.get(); }
  [[nodiscard]] const std::shared_ptr<const ObservedSpace>& shared_observed_space() const noexcept {
    return observed_;
  }

  /// Piece 0's levels.
  [[nodiscard]] const std::vector<FieldLevel>& levels() const { return levels_; }
  [[nodiscard]] std::size_t level_count() const { return levels_.size(); }
  /// The first level's sigma [m] (the coarsest in glide's fits).
  [[nodiscard]] double sigma() const { return levels_.empty() ? 1.0 : levels_.front().sigma; }
  /// Piece 0's sum_l b_l [m].
  [[nodiscard]] double b() const { return b_; }
  /// Piece 0's trusted region (its min_gradient_norm is the field's).
  [[nodiscard]] const TrustedRegion& trusted_region() const { return region_; }
  /// The gated pieces (pieces 1..), each a one-piece field whose trusted region is its gate.
  [[nodiscard]] const std::vector<DistanceField>& gated_pieces() const { return gated_; }
  /// 1 + the gated pieces.
  [[nodiscard]] std::size_t piece_count() const { return 1 + gated_.size(); }
  /// Support vectors over all levels of all pieces.
  [[nodiscard]] Eigen::Index size() const { return size_; }
  /// sum over every level of every piece of sum_i |a_i| [m]: the scale of the fast path's
  /// error bound (|fast - reference| <= 1e-5 of it; a max is off by at most its worst piece).
  [[nodiscard]] double sum_abs_coefficients() const { return sum_abs_coefficients_; }

 private:
  // Piece 0 alone (status against its own region).
  [[nodiscard]] FieldSample EvaluateOwn(const Eigen::Vector3d& x) const noexcept;
  [[nodiscard]] double GammaOwn(const Eigen::Vector3d& x) const noexcept;
  [[nodiscard]] FieldSample EvaluateReferenceOwn(const Eigen::Vector3d& x) const noexcept;
  [[nodiscard]] bool InOwnRegion(const Eigen::Vector3d& x) const noexcept;

  // A level's slice of the fast path's arrays.
  struct Block {
    std::size_t offset = 0;  // first float of the block in soa_
    std::size_t padded = 0;  // support vectors, padded to a multiple of 16
    double lambda = 0.5;     // [1/m^2]
  };

  std::vector<FieldLevel> levels_;
  double b_ = 0.0;
  TrustedRegion region_;
  Eigen::Index size_ = 0;
  double sum_abs_coefficients_ = 0.0;
  // Fast path: support vectors relative to origin_ (so float keeps sub-micrometre
  // resolution), per level a structure of arrays [x | y | z | a], each `padded` floats
  // long; padding lanes have a = 0 and contribute nothing.
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  std::vector<Block> blocks_;
  std::vector<float> soa_;
  std::vector<DistanceField> gated_;  // pieces 1..; each has no gated pieces of its own
  std::shared_ptr<const ObservedSpace> observed_;  // nullptr: the domain is trusted
};

}  // namespace glide
