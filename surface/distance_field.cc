// DistanceField: Gamma(x) = sum_i a_i exp(-lambda |x - x_i|^2) + b and its gradient
// (docs/method.md section 1, the paper's Eq. 11-12).
//
// The fast path is a structure-of-arrays float loop written with Highway and compiled
// for every x86 target Highway knows (SSE4, AVX2, AVX-512, ...); HWY_DYNAMIC_DISPATCH
// picks the best one the CPU has at run time, so the binary does not need -march=native.
// Precision: coordinates are stored relative to the support vectors' centroid, and the
// float lane accumulators are flushed into double every kBlock support vectors, which
// keeps |fast - reference| well inside 1e-5 * sum|a_i| (tests/surface/field_eval_test.cc).

#include <cmath>
#include <cstddef>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "surface/distance_field.cc"
#include <hwy/foreach_target.h>  // IWYU pragma: keep

#include <hwy/contrib/math/math-inl.h>
#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace glide {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Support vectors per float accumulation block before the lane sums go to double.
constexpr std::size_t kBlock = 256;
// Kernel exponents below this give 0: exp(-60) = 8.7e-27 is far below the fast path's error
// bound (1e-5 of sum |a_i|), and a fine level's far support vectors (exponents down to -500)
// would otherwise give denormal floats, which the CPU handles about 10x slower when the
// caller's thread does not flush them to zero (measured: a two-level field at 2.9 ns per
// support vector instead of 1).
constexpr float kMinExponent = -60.0f;

// out[0] = sum a_i K_i; out[1..3] = sum a_i K_i (q - s_i). soa = [x | y | z | a], each
// `stride` floats; n (<= stride) is a multiple of 16 (the padding has a = 0).
void KernelValueGrad(const float* HWY_RESTRICT soa, std::size_t stride, std::size_t n, const float* HWY_RESTRICT q,
                     float neg_lambda, double* HWY_RESTRICT out) {
  const hn::ScalableTag<float> d;
  const std::size_t lanes = hn::Lanes(d);
  const float* HWY_RESTRICT sx = soa;
  const float* HWY_RESTRICT sy = soa + stride;
  const float* HWY_RESTRICT sz = soa + 2 * stride;
  const float* HWY_RESTRICT sa = soa + 3 * stride;
  const auto qx = hn::Set(d, q[0]);
  const auto qy = hn::Set(d, q[1]);
  const auto qz = hn::Set(d, q[2]);
  const auto nl = hn::Set(d, neg_lambda);
  const auto floor = hn::Set(d, kMinExponent);
  double total[4] = {0.0, 0.0, 0.0, 0.0};
  std::size_t i = 0;
  for (std::size_t block = 0; block < n; block += kBlock) {
    const std::size_t end = block + kBlock < n ? block + kBlock : n;
    auto s0 = hn::Zero(d);
    auto s1 = hn::Zero(d);
    auto s2 = hn::Zero(d);
    auto s3 = hn::Zero(d);
    for (i = block; i + lanes <= end; i += lanes) {
      const auto dx = hn::Sub(qx, hn::LoadU(d, sx + i));
      const auto dy = hn::Sub(qy, hn::LoadU(d, sy + i));
      const auto dz = hn::Sub(qz, hn::LoadU(d, sz + i));
      const auto r2 = hn::MulAdd(dx, dx, hn::MulAdd(dy, dy, hn::Mul(dz, dz)));
      const auto arg = hn::Mul(nl, r2);
      const auto e = hn::IfThenZeroElse(hn::Lt(arg, floor), hn::Exp(d, hn::Max(arg, floor)));
      const auto k = hn::Mul(hn::LoadU(d, sa + i), e);
      s0 = hn::Add(s0, k);
      s1 = hn::MulAdd(k, dx, s1);
      s2 = hn::MulAdd(k, dy, s2);
      s3 = hn::MulAdd(k, dz, s3);
    }
    total[0] += static_cast<double>(hn::GetLane(hn::SumOfLanes(d, s0)));
    total[1] += static_cast<double>(hn::GetLane(hn::SumOfLanes(d, s1)));
    total[2] += static_cast<double>(hn::GetLane(hn::SumOfLanes(d, s2)));
    total[3] += static_cast<double>(hn::GetLane(hn::SumOfLanes(d, s3)));
    // Scalar tail, only when the vector length does not divide the block (not on x86).
    for (; i < end; ++i) {
      const double dx = q[0] - sx[i], dy = q[1] - sy[i], dz = q[2] - sz[i];
      const double arg = neg_lambda * (dx * dx + dy * dy + dz * dz);
      const double k = arg < kMinExponent ? 0.0 : sa[i] * std::exp(arg);
      total[0] += k;
      total[1] += k * dx;
      total[2] += k * dy;
      total[3] += k * dz;
    }
  }
  for (int c = 0; c < 4; ++c) out[c] = total[c];
}

// Value only: returns sum a_i K_i.
double KernelValue(const float* HWY_RESTRICT soa, std::size_t stride, std::size_t n, const float* HWY_RESTRICT q,
                   float neg_lambda) {
  const hn::ScalableTag<float> d;
  const std::size_t lanes = hn::Lanes(d);
  const float* HWY_RESTRICT sx = soa;
  const float* HWY_RESTRICT sy = soa + stride;
  const float* HWY_RESTRICT sz = soa + 2 * stride;
  const float* HWY_RESTRICT sa = soa + 3 * stride;
  const auto qx = hn::Set(d, q[0]);
  const auto qy = hn::Set(d, q[1]);
  const auto qz = hn::Set(d, q[2]);
  const auto nl = hn::Set(d, neg_lambda);
  const auto floor = hn::Set(d, kMinExponent);
  double total = 0.0;
  std::size_t i = 0;
  for (std::size_t block = 0; block < n; block += kBlock) {
    const std::size_t end = block + kBlock < n ? block + kBlock : n;
    auto s0 = hn::Zero(d);
    for (i = block; i + lanes <= end; i += lanes) {
      const auto dx = hn::Sub(qx, hn::LoadU(d, sx + i));
      const auto dy = hn::Sub(qy, hn::LoadU(d, sy + i));
      const auto dz = hn::Sub(qz, hn::LoadU(d, sz + i));
      const auto r2 = hn::MulAdd(dx, dx, hn::MulAdd(dy, dy, hn::Mul(dz, dz)));
      const auto arg = hn::Mul(nl, r2);
      const auto e = hn::IfThenZeroElse(hn::Lt(arg, floor), hn::Exp(d, hn::Max(arg, floor)));
      s0 = hn::MulAdd(hn::LoadU(d, sa + i), e, s0);
    }
    total += static_cast<double>(hn::GetLane(hn::SumOfLanes(d, s0)));
    for (; i < end; ++i) {
      const double dx = q[0] - sx[i], dy = q[1] - sy[i], dz = q[2] - sz[i];
      const double arg = neg_lambda * (dx * dx + dy * dy + dz * dz);
      if (arg >= kMinExponent) total += sa[i] * std::exp(arg);
    }
  }
  return total;
}

}  // namespace HWY_NAMESPACE
}  // namespace glide
HWY_AFTER_NAMESPACE();

#if HWY_ONCE

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include <fmt/format.h>

#include "io/error.h"
#include "surface/distance_field.h"
#include "surface/observed_space.h"

namespace glide {

HWY_EXPORT(KernelValueGrad);
HWY_EXPORT(KernelValue);

namespace {

constexpr std::size_t kPadding = 16;  // floats: a multiple of every x86 vector length

bool AllFinite(const Eigen::MatrixXd& m) { return m.allFinite(); }

FieldStatus StatusFor(bool known, double gradient_norm, double min_norm) {
  if (!known) return FieldStatus::kOutsideTrustedRegion;
  if (!(gradient_norm >= min_norm)) return FieldStatus::kWeakGradient;
  return FieldStatus::kOk;
}

// The pieced field's sample (DistanceField's pieced constructor): piece 0's, or a gated
// piece's where its gate holds x and its Gamma is larger; the space and status are the whole
// field's (DistanceField::Space). `own(piece)` evaluates one piece alone, `in_gate(piece)`
// tests its gate.
template <typename Own, typename InGate>
FieldSample MaxOverPieces(const DistanceField& field, const Eigen::Vector3d& x, Own own, InGate in_gate) noexcept {
  FieldSample best = own(field);
  for (const DistanceField& piece : field.gated_pieces()) {
    if (!in_gate(piece)) continue;
    const FieldSample s = own(piece);
    if (s.gamma > best.gamma) best = s;
  }
  best.space = field.Space(x);
  best.status = StatusFor(best.space != FieldSpace::kUnknown, best.gradient.norm(),
                          field.trusted_region().min_gradient_norm);
  return best;
}

}  // namespace

DistanceField::DistanceField(Eigen::Matrix3Xd support_vectors, Eigen::VectorXd coefficients, double sigma, double b,
                             TrustedRegion region)
    : DistanceField(std::vector<FieldLevel>{FieldLevel{std::move(support_vectors), std::move(coefficients), sigma, b}},
                    std::move(region)) {}

DistanceField::DistanceField(std::vector<FieldLevel> levels, TrustedRegion region)
    : levels_(std::move(levels)), region_(std::move(region)) {
  if (levels_.empty()) throw InputError("DistanceField: no level; expected at least one");
  for (std::size_t l = 0; l < levels_.size(); ++l) {
    const FieldLevel& level = levels_[l];
    // Single-level fields keep the messages they always had; levels are named otherwise.
    const std::string where = levels_.size() == 1 ? "DistanceField" : fmt::format("DistanceField level {}", l);
    if (level.support_vectors.cols() != level.coefficients.size()) {
      throw InputError(fmt::format("{}: {} support vectors but {} coefficients; expected equal counts", where,
                                   level.support_vectors.cols(), level.coefficients.size()));
    }
    if (!AllFinite(level.support_vectors)) throw InputError(where + ": support vectors contain NaN or infinity");
    if (!AllFinite(level.coefficients)) throw InputError(where + ": coefficients contain NaN or infinity");
    if (!(std::isfinite(level.sigma) && level.sigma > 0.0)) {
      throw InputError(fmt::format("{}: sigma = {} m; expected a finite value > 0", where, level.sigma));
    }
    if (!std::isfinite(level.b)) throw InputError(fmt::format("{}: b = {}; expected a finite number", where, level.b));
  }
  if (!region_.R_base_box.allFinite() || !region_.center.allFinite() || !region_.half_extent.allFinite() ||
      (region_.half_extent.array() < 0.0).any()) {
    throw InputError("DistanceField: trusted region has non-finite numbers or a negative half extent");
  }
  if ((region_.R_base_box.transpose() * region_.R_base_box - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() >
      1e-6) {
    throw InputError("DistanceField: trusted region axes (R_base_box) are not orthonormal");
  }
  if (!(std::isfinite(region_.min_gradient_norm) && region_.min_gradient_norm >= 0.0)) {
    throw InputError("DistanceField: trusted region min_gradient_norm must be finite and >= 0");
  }

  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const FieldLevel& level : levels_) {
    b_ += level.b;
    size_ += level.coefficients.size();
    sum_abs_coefficients_ += level.coefficients.cwiseAbs().sum();
    sum += level.support_vectors.rowwise().sum();
  }
  origin_ = size_ == 0            ? Eigen::Vector3d::Zero()
            : levels_.size() == 1 ? Eigen::Vector3d(levels_.front().support_vectors.rowwise().mean())
                                  : Eigen::Vector3d(sum / static_cast<double>(size_));
  std::size_t total = 0;
  for (const FieldLevel& level : levels_) {
    const auto n = static_cast<std::size_t>(level.coefficients.size());
    if (n == 0) continue;  // a level without support vectors is its constant alone
    Block block;
    block.offset = total;
    block.padded = (n + kPadding - 1) / kPadding * kPadding;
    block.lambda = 1.0 / (2.0 * level.sigma * level.sigma);
    blocks_.push_back(block);
    total += 4 * block.padded;
  }
  soa_.assign(total, 0.0f);
  std::size_t b = 0;
  for (const FieldLevel& level : levels_) {
    const auto n = static_cast<std::size_t>(level.coefficients.size());
    if (n == 0) continue;
    const Block& block = blocks_[b++];
    float* soa = soa_.data() + block.offset;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d p = level.support_vectors.col(static_cast<Eigen::Index>(i)) - origin_;
      soa[i] = static_cast<float>(p.x());
      soa[block.padded + i] = static_cast<float>(p.y());
      soa[2 * block.padded + i] = static_cast<float>(p.z());
      soa[3 * block.padded + i] = static_cast<float>(level.coefficients[static_cast<Eigen::Index>(i)]);
    }
  }
}

DistanceField::DistanceField(std::vector<FieldLevel> levels, TrustedRegion region, std::vector<FieldPiece> gated)
    : DistanceField(std::move(levels), std::move(region)) {
  gated_.reserve(gated.size());
  for (std::size_t k = 0; k < gated.size(); ++k) {
    try {
      gated_.emplace_back(std::move(gated[k].levels), std::move(gated[k].gate));
    } catch (const InputError& e) {
      // e.what() starts with "DistanceField"; name the piece (pieces count from 0, the ungated one).
      const std::string message = e.what();
      throw InputError(fmt::format("DistanceField piece {}{}", k + 1,
                                   message.rfind("DistanceField", 0) == 0 ? message.substr(13) : ": " + message));
    }
    size_ += gated_.back().size_;
    sum_abs_coefficients_ += gated_.back().sum_abs_coefficients_;
  }
}

const char* ToString(FieldSpace space) {
  switch (space) {
    case FieldSpace::kTrusted:
      return "trusted";
    case FieldSpace::kFree:
      return "free";
    case FieldSpace::kUnknown:
      return "unknown";
  }
  return "unknown";
}

FieldSpace DistanceField::Space(const Eigen::Vector3d& x) const noexcept {
  if (!InDomain(x)) return FieldSpace::kUnknown;
  return observed_ ? observed_->Classify(x) : FieldSpace::kTrusted;
}

bool DistanceField::InDomain(const Eigen::Vector3d& x) const noexcept {
  if (InOwnRegion(x)) return true;
  for (const DistanceField& piece : gated_) {
    if (piece.InOwnRegion(x)) return true;
  }
  return false;
}

bool DistanceField::InOwnRegion(const Eigen::Vector3d& x) const noexcept {
  const Eigen::Vector3d local = region_.R_base_box.transpose() * (x - region_.center);
  // Written so that NaN is outside.
  return local.x() >= -region_.half_extent.x() && local.x() <= region_.half_extent.x() &&
         local.y() >= -region_.half_extent.y() && local.y() <= region_.half_extent.y() &&
         local.z() >= -region_.half_extent.z() && local.z() <= region_.half_extent.z();
}

FieldSample DistanceField::Evaluate(const Eigen::Vector3d& x) const noexcept {
  return MaxOverPieces(
      *this, x, [&x](const DistanceField& piece) noexcept { return piece.EvaluateOwn(x); },
      [&x](const DistanceField& piece) noexcept { return piece.InOwnRegion(x); });
}

FieldSample DistanceField::EvaluateOwn(const Eigen::Vector3d& x) const noexcept {
  FieldSample s;
  const Eigen::Vector3d rel = x - origin_;
  const float q[3] = {static_cast<float>(rel.x()), static_cast<float>(rel.y()), static_cast<float>(rel.z())};
  double value = 0.0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  for (const Block& block : blocks_) {
    double sums[4] = {0.0, 0.0, 0.0, 0.0};
    HWY_DYNAMIC_DISPATCH(KernelValueGrad)(soa_.data() + block.offset, block.padded, block.padded, q,
                                          static_cast<float>(-block.lambda), sums);
    value += sums[0];
    gradient += Eigen::Vector3d(sums[1], sums[2], sums[3]) * (-2.0 * block.lambda);
  }
  s.gamma = value + b_;
  s.gradient = gradient;
  const double norm = s.gradient.norm();
  if (norm > 0.0 && std::isfinite(norm)) s.normal = s.gradient / norm;
  s.status = StatusFor(InOwnRegion(x), norm, region_.min_gradient_norm);
  return s;
}

double DistanceField::Gamma(const Eigen::Vector3d& x) const noexcept {
  double value = GammaOwn(x);
  for (const DistanceField& piece : gated_) {
    if (piece.InOwnRegion(x)) value = std::max(value, piece.GammaOwn(x));
  }
  return value;
}

double DistanceField::GammaOwn(const Eigen::Vector3d& x) const noexcept {
  const Eigen::Vector3d rel = x - origin_;
  const float q[3] = {static_cast<float>(rel.x()), static_cast<float>(rel.y()), static_cast<float>(rel.z())};
  double value = b_;
  for (const Block& block : blocks_) {
    value += HWY_DYNAMIC_DISPATCH(KernelValue)(soa_.data() + block.offset, block.padded, block.padded, q,
                                               static_cast<float>(-block.lambda));
  }
  return value;
}

void DistanceField::EvaluateBatch(const Eigen::Matrix3Xd& x, std::vector<FieldSample>& out) const {
  out.resize(static_cast<std::size_t>(x.cols()));
  for (Eigen::Index j = 0; j < x.cols(); ++j) out[static_cast<std::size_t>(j)] = Evaluate(x.col(j));
}

namespace {

// One level's sum_i a_i K_i and sum_i a_i K_i (x - x_i), in libsvm's operation order
// (sum of squared differences, then exp).
double LevelSums(const FieldLevel& level, const Eigen::Vector3d& x, Eigen::Vector3d& weighted, double& lambda) noexcept {
  lambda = 1.0 / (2.0 * level.sigma * level.sigma);
  double value = 0.0;
  weighted.setZero();
  for (Eigen::Index i = 0; i < level.coefficients.size(); ++i) {
    const Eigen::Vector3d diff = x - level.support_vectors.col(i);
    double r2 = 0.0;
    for (int c = 0; c < 3; ++c) r2 += diff[c] * diff[c];
    const double k = level.coefficients[i] * std::exp(-lambda * r2);
    value += k;
    weighted += k * diff;
  }
  return value;
}

}  // namespace

FieldSample DistanceField::EvaluateReference(const Eigen::Vector3d& x) const noexcept {
  return MaxOverPieces(
      *this, x, [&x](const DistanceField& piece) noexcept { return piece.EvaluateReferenceOwn(x); },
      [&x](const DistanceField& piece) noexcept { return piece.InOwnRegion(x); });
}

FieldSample DistanceField::EvaluateReferenceOwn(const Eigen::Vector3d& x) const noexcept {
  FieldSample s;
  double value = 0.0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
  for (const FieldLevel& level : levels_) {
    Eigen::Vector3d weighted;
    double lambda = 0.0;
    value += LevelSums(level, x, weighted, lambda) + level.b;
    gradient += weighted * (-2.0 * lambda);
  }
  s.gamma = value;
  s.gradient = gradient;
  const double norm = s.gradient.norm();
  if (norm > 0.0 && std::isfinite(norm)) s.normal = s.gradient / norm;
  s.status = StatusFor(InOwnRegion(x), norm, region_.min_gradient_norm);
  return s;
}

double DistanceField::LevelGammaReference(const Eigen::Vector3d& x, std::size_t level) const noexcept {
  if (level >= levels_.size()) return 0.0;
  Eigen::Vector3d weighted;
  double lambda = 0.0;
  return LevelSums(levels_[level], x, weighted, lambda) + levels_[level].b;
}

}  // namespace glide

#endif  // HWY_ONCE
