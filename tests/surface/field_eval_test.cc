// DistanceField evaluation: the double reference against libsvm's own svm_predict, the
// fast path against the reference, the gradient against central differences, the
// trusted region and weak-gradient status, and constructor validation.

#include <libsvm/svm.h>

#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/distance_field.h"
#include "surface/svm_adapter.h"
#include "surface/svm_adapter_internal.h"
#include "surface/training_set.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {


TrustedRegion UnitBox() {
  TrustedRegion r;
  r.center = Eigen::Vector3d(0.0, 0.0, 0.3);
  r.half_extent = Eigen::Vector3d(0.2, 0.2, 0.15);
  return r;
}

// A random field with n support vectors in a 0.3 m box and coefficients of mixed sign.
DistanceField RandomField(int n, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.15, 0.15), a(-0.5, 0.5);
  Eigen::Matrix3Xd sv(3, n);
  Eigen::VectorXd coef(n);
  for (int i = 0; i < n; ++i) {
    sv.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + 0.3 * u(rng));
    coef[i] = a(rng);
  }
  return DistanceField(sv, coef, sigma, 0.01, UnitBox());
}

TEST(FieldEval, ReferenceMatchesLibsvmSvmPredictOnTheSameTrainedModel) {
  // Train with libsvm directly, convert with the same function the fit uses.
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u);
  TrainingOptions options;
  options.max_surface_points = 300;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "wave"), options);
  const auto n = static_cast<std::size_t>(set.x.cols());
  std::vector<svm_node> nodes(4 * n);
  std::vector<svm_node*> rows(n);
  std::vector<double> labels(set.y.data(), set.y.data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, set.x(c, static_cast<Eigen::Index>(i))};
    nodes[4 * i + 3] = {-1, 0.0};
    rows[i] = &nodes[4 * i];
  }
  svm_problem problem{static_cast<int>(n), labels.data(), rows.data()};
  const double sigma = 0.05;
  svm_parameter param{};
  param.svm_type = EPSILON_SVR;
  param.kernel_type = RBF;
  param.gamma = 1.0 / (2.0 * sigma * sigma);
  param.C = 100.0;
  param.p = 0.002;
  param.eps = 1e-3;
  param.cache_size = 100;
  param.shrinking = 1;
  internal::RouteLibsvmOutput();  // glide's print function: nothing printed, glide's fits keep counting
  ASSERT_EQ(svm_check_parameter(&problem, &param), nullptr);
  svm_model* model = svm_train(&problem, &param);
  ASSERT_NE(model, nullptr);
  const DistanceField field = internal::FieldFromLibsvmModel(*model, sigma, set.region);
  ASSERT_GT(field.size(), 20);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  double worst = 0.0;
  for (int k = 0; k < 500; ++k) {
    const Eigen::Vector3d x(u(rng), u(rng), 0.3 + 0.5 * u(rng));
    const svm_node q[4] = {{1, x.x()}, {2, x.y()}, {3, x.z()}, {-1, 0.0}};
    worst = std::max(worst, std::abs(field.EvaluateReference(x).gamma - svm_predict(model, q)));
  }
  EXPECT_LE(worst, 1e-9);
  // The same holds through the model wrapper the benchmarks use.
  const internal::LibsvmModel wrapped(field);
  const Eigen::Vector3d x(0.01, -0.02, 0.31);
  EXPECT_NEAR(wrapped.Predict(x), field.EvaluateReference(x).gamma, 1e-9);
  svm_free_and_destroy_model(&model);
}

// A random field of levels (n support vectors, sigma) each, coefficients shrinking with sigma
// as a fine level's residual does.
DistanceField RandomLevels(const std::vector<std::pair<int, double>>& levels, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.15, 0.15), a(-0.5, 0.5);
  std::vector<FieldLevel> out;
  for (const auto& [n, sigma] : levels) {
    FieldLevel level;
    level.support_vectors.resize(3, n);
    level.coefficients.resize(n);
    for (int i = 0; i < n; ++i) {
      level.support_vectors.col(i) = Eigen::Vector3d(u(rng), u(rng), 0.3 + 0.3 * u(rng));
      level.coefficients[i] = a(rng) * sigma;
    }
    level.sigma = sigma;
    level.b = 0.01 * a(rng);
    out.push_back(std::move(level));
  }
  return DistanceField(std::move(out), UnitBox());
}

svm_model* TrainLibsvm(const Eigen::Matrix3Xd& x, const Eigen::VectorXd& y, double sigma, double C, double epsilon,
                       std::vector<svm_node>& nodes, std::vector<svm_node*>& rows, std::vector<double>& labels,
                       svm_problem& problem) {
  const auto n = static_cast<std::size_t>(x.cols());
  nodes.resize(4 * n);
  rows.resize(n);
  labels.assign(y.data(), y.data() + n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) nodes[4 * i + static_cast<std::size_t>(c)] = {c + 1, x(c, static_cast<Eigen::Index>(i))};
    nodes[4 * i + 3] = {-1, 0.0};
    rows[i] = &nodes[4 * i];
  }
  problem = svm_problem{static_cast<int>(n), labels.data(), rows.data()};
  svm_parameter param{};
  param.svm_type = EPSILON_SVR;
  param.kernel_type = RBF;
  param.gamma = 1.0 / (2.0 * sigma * sigma);
  param.C = C;
  param.p = epsilon;
  param.eps = 1e-3;
  param.cache_size = 100;
  param.shrinking = 1;
  internal::RouteLibsvmOutput();  // glide's print function: nothing printed, glide's fits keep counting
  EXPECT_EQ(svm_check_parameter(&problem, &param), nullptr);
  return svm_train(&problem, &param);
}

TEST(FieldEval, EachLevelsReferenceMatchesLibsvmSvmPredictOfThatLevel) {
  // A coarse level on the training set and a fine one on its residual, as the fit builds them.
  const SurfaceCloud cloud = test::SampleShape(test::WaveShape(), 0.012, 0.001, 3u);
  TrainingOptions options;
  options.max_surface_points = 300;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "wave"), options);
  std::vector<svm_node> nodes0, nodes1;
  std::vector<svm_node*> rows0, rows1;
  std::vector<double> labels0, labels1;
  svm_problem problem0{}, problem1{};
  svm_model* coarse = TrainLibsvm(set.x, set.y, 0.05, 100.0, 0.002, nodes0, rows0, labels0, problem0);
  ASSERT_NE(coarse, nullptr);
  const DistanceField coarse_field = internal::FieldFromLibsvmModel(*coarse, 0.05, set.region);
  Eigen::VectorXd residual(set.x.cols());
  for (Eigen::Index i = 0; i < set.x.cols(); ++i) residual[i] = set.y[i] - coarse_field.EvaluateReference(set.x.col(i)).gamma;
  svm_model* fine = TrainLibsvm(set.x, residual, 0.015, 1.0, 0.0002, nodes1, rows1, labels1, problem1);
  ASSERT_NE(fine, nullptr);
  const DistanceField field({internal::LevelFromLibsvmModel(*coarse, 0.05), internal::LevelFromLibsvmModel(*fine, 0.015)},
                            set.region);
  ASSERT_EQ(field.level_count(), 2u);
  ASSERT_GT(field.levels()[1].coefficients.size(), 20);
  const internal::LibsvmModel wrapped0(field, 0), wrapped1(field, 1);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  double worst = 0.0;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d x(u(rng), u(rng), 0.3 + 0.5 * u(rng));
    const svm_node q[4] = {{1, x.x()}, {2, x.y()}, {3, x.z()}, {-1, 0.0}};
    const double p0 = svm_predict(coarse, q), p1 = svm_predict(fine, q);
    worst = std::max(worst, std::abs(field.LevelGammaReference(x, 0) - p0));
    worst = std::max(worst, std::abs(field.LevelGammaReference(x, 1) - p1));
    worst = std::max(worst, std::abs(field.EvaluateReference(x).gamma - (p0 + p1)));
    worst = std::max(worst, std::abs(wrapped0.Predict(x) - p0));
    worst = std::max(worst, std::abs(wrapped1.Predict(x) - p1));
  }
  EXPECT_LE(worst, 1e-9);
  EXPECT_THROW(internal::LibsvmModel(field, 2), InputError);
  svm_free_and_destroy_model(&coarse);
  svm_free_and_destroy_model(&fine);
}

TEST(FieldEval, MultiLevelFastPathMatchesReferenceAndGradientMatchesCentralDifferences) {
  for (const auto& spec : std::vector<std::vector<std::pair<int, double>>>{
           {{300, 0.05}, {100, 0.01}}, {{1000, 0.08}, {7, 0.02}, {513, 0.006}}, {{0, 0.1}, {40, 0.01}}}) {
    const DistanceField field = RandomLevels(spec, static_cast<unsigned>(spec.size() * 31 + spec[0].first));
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> u(-0.15, 0.15);
    const double bound = 1e-5 * field.sum_abs_coefficients();
    // The gradient's scale: the narrowest level's 2 lambda times its half width.
    double grad_scale = 0.0;
    for (const FieldLevel& level : field.levels()) grad_scale = std::max(grad_scale, 0.5 / (level.sigma * level.sigma));
    double worst_value = 0.0, worst_grad = 0.0, worst_fd = 0.0;
    for (int k = 0; k < 200; ++k) {
      // Near the support vectors, where every level matters.
      const Eigen::Vector3d x(u(rng), u(rng), 0.3 + u(rng));
      const FieldSample fast = field.Evaluate(x);
      const FieldSample ref = field.EvaluateReference(x);
      worst_value = std::max(worst_value, std::abs(fast.gamma - ref.gamma));
      worst_value = std::max(worst_value, std::abs(field.Gamma(x) - ref.gamma));
      worst_grad = std::max(worst_grad, (fast.gradient - ref.gradient).norm() / grad_scale);
      EXPECT_EQ(fast.status, ref.status);
      double sum = 0.0;
      for (std::size_t l = 0; l < field.level_count(); ++l) sum += field.LevelGammaReference(x, l);
      EXPECT_NEAR(sum, ref.gamma, 1e-12);
      const double h = 1e-6;
      const Eigen::Vector3d numeric = test::ReferenceGradientByCentralDifferences(field, x, h);
      worst_fd = std::max(worst_fd, (ref.gradient - numeric).norm() / std::max(1.0, numeric.norm()));
    }
    EXPECT_LE(worst_value, bound) << field.level_count() << " levels";
    EXPECT_LE(worst_grad, bound) << field.level_count() << " levels";
    EXPECT_LE(worst_fd, 1e-6) << field.level_count() << " levels";
    EXPECT_GT(worst_value, 0.0);  // the fast path is float: a zero difference would mean it was not compared
  }
}

TEST(FieldEval, FarSupportVectorsOfANarrowLevelAddExactlyNothingOnTheFastPath) {
  // exp(-lambda r^2) below exp(-60) counts as 0 (no denormal floats): 11 sigmas away a 1 cm
  // level's support vectors give exactly 0, value and gradient (without the cut they would
  // give about 1e-25); 5 sigmas away (exponent -12.5) they still count.
  FieldLevel fine{Eigen::Matrix3Xd::Zero(3, 32), Eigen::VectorXd::Constant(32, 0.5), 0.01, 0.0};
  for (int i = 0; i < 32; ++i) fine.support_vectors.col(i) = Eigen::Vector3d(0.11, 0.001 * i, 0.3);
  const DistanceField field({fine}, UnitBox());
  const Eigen::Vector3d far(0.0, 0.0, 0.3);
  EXPECT_EQ(field.Gamma(far), 0.0);
  const FieldSample s = field.Evaluate(far);
  EXPECT_EQ(s.gamma, 0.0);
  EXPECT_EQ(s.gradient, Eigen::Vector3d::Zero());
  EXPECT_EQ(s.status, FieldStatus::kWeakGradient);
  EXPECT_GT(field.EvaluateReference(far).gamma, 0.0);  // the double reference keeps it (1e-26)
  const Eigen::Vector3d near(0.06, 0.0, 0.3);
  EXPECT_GT(field.Gamma(near), 1e-7);
  EXPECT_NEAR(field.Evaluate(near).gamma, field.EvaluateReference(near).gamma, 1e-5 * field.sum_abs_coefficients());
}

TEST(FieldEval, FastPathMatchesReferenceWithinBoundOfSumAbsCoefficients) {
  for (int n : {1, 7, 100, 1000, 3001}) {
    const DistanceField field = RandomField(n, 0.08, 11u + static_cast<unsigned>(n));
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> u(-0.25, 0.25);
    const double bound = 1e-5 * field.sum_abs_coefficients();
    double worst_value = 0.0, worst_grad = 0.0;
    for (int k = 0; k < 300; ++k) {
      const Eigen::Vector3d x(u(rng), u(rng), 0.3 + u(rng));
      const FieldSample fast = field.Evaluate(x);
      const FieldSample ref = field.EvaluateReference(x);
      worst_value = std::max(worst_value, std::abs(fast.gamma - ref.gamma));
      // The gradient carries a factor 2 lambda (1/m^2 times m): compare it on its own scale.
      worst_grad = std::max(worst_grad, (fast.gradient - ref.gradient).norm() / (2.0 * (1.0 / (2.0 * 0.08 * 0.08)) * 0.5));
      EXPECT_NEAR(field.Gamma(x), ref.gamma, bound);
      EXPECT_EQ(fast.status, ref.status);
    }
    EXPECT_LE(worst_value, bound) << n << " support vectors";
    EXPECT_LE(worst_grad, bound) << n << " support vectors";
  }
}

// A pieced field: RandomField as piece 0 and one gated piece, a narrower random field in a box
// that covers part of piece 0's region and reaches beyond it (+x).
DistanceField RandomPieced(unsigned seed) {
  const DistanceField base = RandomField(300, 0.05, seed);
  const DistanceField side = RandomField(200, 0.03, seed + 1);
  FieldPiece piece;
  piece.levels = side.levels();
  piece.levels[0].b = 0.2;  // so that the side wins in a good part of its gate
  piece.gate.center = Eigen::Vector3d(0.15, 0.0, 0.3);
  piece.gate.half_extent = Eigen::Vector3d(0.1, 0.1, 0.1);
  return DistanceField(base.levels(), base.trusted_region(), {piece});
}

TEST(FieldEval, PiecedFieldIsTheMaxOfTheGatedPiecesWithTheWinnersGradient) {
  const DistanceField field = RandomPieced(5u);
  ASSERT_EQ(field.piece_count(), 2u);
  const DistanceField& side = field.gated_pieces()[0];
  const DistanceField base(field.levels(), field.trusted_region());
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-0.15, 0.25), v(-0.15, 0.15);
  const double bound = 1e-5 * field.sum_abs_coefficients();
  EXPECT_EQ(field.size(), base.size() + side.size());
  int side_wins = 0, base_wins_in_gate = 0, outside_gate = 0;
  double worst_value = 0.0, worst_fd = 0.0;
  for (int k = 0; k < 400; ++k) {
    const Eigen::Vector3d x(u(rng), v(rng), 0.3 + v(rng));
    const FieldSample ref = field.EvaluateReference(x);
    const FieldSample ref0 = base.EvaluateReference(x);
    const bool in_gate = side.InDomain(x);
    const FieldSample ref1 = side.EvaluateReference(x);
    const bool side_wins_here = in_gate && ref1.gamma > ref0.gamma;
    const FieldSample& winner = side_wins_here ? ref1 : ref0;
    side_wins += side_wins_here;
    base_wins_in_gate += in_gate && !side_wins_here;
    outside_gate += !in_gate;
    EXPECT_EQ(ref.gamma, winner.gamma) << k;
    EXPECT_TRUE(ref.gradient == winner.gradient) << k;
    EXPECT_EQ(field.InDomain(x), base.InDomain(x) || in_gate) << k;
    const FieldSample fast = field.Evaluate(x);
    worst_value = std::max(worst_value, std::abs(fast.gamma - ref.gamma));
    worst_value = std::max(worst_value, std::abs(field.Gamma(x) - ref.gamma));
    // Away from where the pieces swap (and from the gate's faces), the gradient is the
    // derivative of the max.
    if (std::abs(ref1.gamma - ref0.gamma) > 5.0 * bound && (side.InDomain(x + Eigen::Vector3d::Constant(1e-4)) == in_gate) &&
        (side.InDomain(x - Eigen::Vector3d::Constant(1e-4)) == in_gate)) {
      const double h = 1e-6;
      const Eigen::Vector3d numeric = test::ReferenceGradientByCentralDifferences(field, x, h);
      worst_fd = std::max(worst_fd, (ref.gradient - numeric).norm() / std::max(1.0, numeric.norm()));
      // The fast path picks the same winner there: its gradient is that piece's, within the
      // bound scaled by the narrower piece's 2 lambda times its half width.
      EXPECT_LE((fast.gradient - ref.gradient).norm() / (0.5 / (0.03 * 0.03)), bound) << k;
    }
  }
  EXPECT_GT(side_wins, 20);
  EXPECT_GT(base_wins_in_gate, 20);
  EXPECT_GT(outside_gate, 20);
  EXPECT_LE(worst_value, bound);
  EXPECT_GT(worst_value, 0.0);
  EXPECT_LE(worst_fd, 1e-6);
  // Beyond piece 0's region but inside the gate: trusted (the gate belongs to the region).
  const Eigen::Vector3d beyond(0.22, 0.0, 0.3);
  EXPECT_FALSE(base.InDomain(beyond));
  EXPECT_TRUE(field.InDomain(beyond));
  EXPECT_NE(field.Evaluate(beyond).status, FieldStatus::kOutsideTrustedRegion);
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.3, 0.0, 0.3)).status, FieldStatus::kOutsideTrustedRegion);
}

TEST(FieldEval, OnePieceThroughThePiecesConstructorIsBitIdentical) {
  const DistanceField one = RandomField(300, 0.05, 11u);
  const DistanceField same(one.levels(), one.trusted_region(), {});
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector3d x(u(rng), u(rng), 0.3 + u(rng));
    const FieldSample a = one.Evaluate(x), b = same.Evaluate(x);
    EXPECT_EQ(a.gamma, b.gamma);
    EXPECT_TRUE(a.gradient == b.gradient);
    EXPECT_EQ(a.status, b.status);
    EXPECT_EQ(one.Gamma(x), same.Gamma(x));
  }
}

TEST(FieldEval, PiecesConstructorRejectsABadGateOrPiece) {
  const DistanceField base = RandomField(20, 0.05, 3u);
  FieldPiece good;
  good.levels = base.levels();
  good.gate = UnitBox();
  auto expect_rejected = [&](FieldPiece piece, const std::string& fragment) {
    try {
      (void)DistanceField(base.levels(), base.trusted_region(), {good, piece});
      ADD_FAILURE() << "accepted a bad piece: " << fragment;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("piece 2"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  FieldPiece bad = good;
  bad.gate.half_extent.y() = -0.01;
  expect_rejected(bad, "half extent");
  bad = good;
  bad.gate.center.x() = NAN;
  expect_rejected(bad, "non-finite");
  bad = good;
  bad.gate.R_base_box(0, 1) = 0.5;
  expect_rejected(bad, "orthonormal");
  bad = good;
  bad.levels[0].sigma = 0.0;
  expect_rejected(bad, "sigma");
  bad = good;
  bad.levels.clear();
  expect_rejected(bad, "no level");
}

TEST(FieldEval, GradientMatchesCentralDifferencesOfReference) {
  const DistanceField field = RandomField(200, 0.06, 4u);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  const double h = 1e-5;
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d x(u(rng), u(rng), 0.3 + u(rng));
    const Eigen::Vector3d numeric = test::ReferenceGradientByCentralDifferences(field, x, h);
    const Eigen::Vector3d analytic = field.EvaluateReference(x).gradient;
    EXPECT_LE((analytic - numeric).norm(), 1e-6 * std::max(1.0, numeric.norm())) << k;
  }
}

TEST(FieldEval, BatchEqualsSinglePoint) {
  const DistanceField field = RandomField(50, 0.1, 1u);
  Eigen::Matrix3Xd x = Eigen::Matrix3Xd::Random(3, 20) * 0.1;
  std::vector<FieldSample> out;
  field.EvaluateBatch(x, out);
  ASSERT_EQ(out.size(), 20u);
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(out[static_cast<std::size_t>(i)].gamma, field.Evaluate(x.col(i)).gamma);
  }
}

TEST(FieldEval, StatusFlagsOutsideRegionAndWeakGradient) {
  // One Gaussian bump: the gradient vanishes at its centre and far away.
  Eigen::Matrix3Xd sv(3, 1);
  sv.col(0) = Eigen::Vector3d(0.0, 0.0, 0.3);
  const DistanceField field(sv, Eigen::VectorXd::Constant(1, 1.0), 0.05, 0.0, UnitBox());
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.0, 0.0, 0.3)).status, FieldStatus::kWeakGradient);
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.05, 0.0, 0.3)).status, FieldStatus::kOk);
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.0, 0.0, 0.5)).status, FieldStatus::kOutsideTrustedRegion);
  EXPECT_EQ(field.Evaluate(Eigen::Vector3d(0.25, 0.0, 0.3)).status, FieldStatus::kOutsideTrustedRegion);
  EXPECT_FALSE(field.InDomain(Eigen::Vector3d(NAN, 0.0, 0.3)));
  EXPECT_TRUE(field.InDomain(Eigen::Vector3d(0.19, -0.19, 0.16)));
  // The normal points along the gradient (away from the bump's centre, outward of -Gamma).
  const FieldSample s = field.Evaluate(Eigen::Vector3d(0.0, 0.05, 0.3));
  EXPECT_NEAR(s.normal.y(), -1.0, 1e-6);
}

TEST(FieldEval, TrainedRegionCoversDataAndShellButNotBesideOrAbove) {
  const test::AnalyticShape plane = test::PlaneShape();
  const SurfaceCloud cloud = test::SampleShape(plane, 0.01, 0.001, 2u);
  TrainingOptions options;
  const TrainingSet set = BuildTrainingSet(ValidatedSurface(cloud, "plane"), options);
  const DistanceField field(Eigen::Matrix3Xd(3, 0), Eigen::VectorXd(0), 0.1, 0.0, set.region);
  EXPECT_TRUE(field.InDomain(plane.Point(0.0, 0.0)));
  EXPECT_TRUE(field.InDomain(plane.Point(0.1, -0.1) + 0.095 * plane.Normal(0.1, -0.1)));
  EXPECT_TRUE(field.InDomain(plane.Point(-0.1, 0.1) - 0.009 * plane.Normal(-0.1, 0.1)));
  EXPECT_FALSE(field.InDomain(plane.Point(0.0, 0.0) + 0.13 * plane.Normal(0.0, 0.0)));
  EXPECT_FALSE(field.InDomain(plane.Point(0.0, 0.0) - 0.03 * plane.Normal(0.0, 0.0)));
  EXPECT_FALSE(field.InDomain(plane.Point(0.2, 0.0)));
}

TEST(FieldEval, ConstructorRejectsBadInput) {
  Eigen::Matrix3Xd sv = Eigen::Matrix3Xd::Zero(3, 2);
  EXPECT_THROW(DistanceField(sv, Eigen::VectorXd::Ones(3), 0.1, 0.0, UnitBox()), InputError);
  EXPECT_THROW(DistanceField(sv, Eigen::VectorXd::Ones(2), 0.0, 0.0, UnitBox()), InputError);
  EXPECT_THROW(DistanceField(sv, Eigen::VectorXd::Constant(2, NAN), 0.1, 0.0, UnitBox()), InputError);
  sv(1, 1) = INFINITY;
  EXPECT_THROW(DistanceField(sv, Eigen::VectorXd::Ones(2), 0.1, 0.0, UnitBox()), InputError);
  EXPECT_THROW(DistanceField(std::vector<FieldLevel>{}, UnitBox()), InputError);
  FieldLevel good{Eigen::Matrix3Xd::Zero(3, 2), Eigen::VectorXd::Ones(2), 0.1, 0.0};
  FieldLevel bad = good;
  bad.sigma = -0.01;
  try {
    (void)DistanceField({good, bad}, UnitBox());
    ADD_FAILURE() << "accepted a level with sigma < 0";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("level 1"), std::string::npos) << e.what();
  }
  bad = good;
  bad.b = NAN;
  EXPECT_THROW((void)DistanceField({good, bad}, UnitBox()), InputError);
  TrustedRegion skew = UnitBox();
  skew.R_base_box(0, 1) = 0.5;
  EXPECT_THROW(DistanceField(Eigen::Matrix3Xd::Zero(3, 2), Eigen::VectorXd::Ones(2), 0.1, 0.0, skew), InputError);
}

}  // namespace
}  // namespace glide
