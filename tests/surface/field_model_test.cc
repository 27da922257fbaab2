// The model file: round trip, and each kind of damage rejected with a clear InputError.

#include <cmath>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "surface/field_model.h"
#include "surface/svr_fit.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

FieldFit SmallFit() {
  const SurfaceCloud cloud = test::SampleShape(test::SphereCapShape(), 0.01, 0.001, 4u);
  FitOptions options;
  options.preset = FieldPreset::kPaper;
  options.offsets = {0.01};
  options.epsilon = 0.002;
  options.max_points = 200;
  return FitDistanceField(cloud, options, "cap");
}

void ExpectRejected(const nlohmann::json& doc, const std::string& fragment) {
  try {
    (void)ParseFieldModel(doc, "model.json");
    FAIL() << "accepted a model that should fail with: " << fragment;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("model.json"), std::string::npos) << e.what();
  }
}

TEST(FieldModel, RoundTripIsExactAndSelfDescribing) {
  const FieldFit fit = SmallFit();
  ASSERT_GT(fit.field.size(), 5);
  test::TempDir dir;
  const auto path = dir / "cap.model";  // any name: the format is recognised by content
  WriteFieldModel(path, fit);
  const FieldModel loaded = ReadFieldModel(path);
  EXPECT_EQ(loaded.field.size(), fit.field.size());
  EXPECT_EQ(loaded.field.sigma(), fit.field.sigma());
  EXPECT_EQ(loaded.field.b(), fit.field.b());
  ASSERT_EQ(loaded.field.level_count(), fit.field.level_count());
  for (std::size_t l = 0; l < fit.field.level_count(); ++l) {
    EXPECT_TRUE(loaded.field.levels()[l].support_vectors == fit.field.levels()[l].support_vectors) << l;
    EXPECT_TRUE(loaded.field.levels()[l].coefficients == fit.field.levels()[l].coefficients) << l;
    EXPECT_EQ(loaded.field.levels()[l].sigma, fit.field.levels()[l].sigma) << l;
    EXPECT_EQ(loaded.field.levels()[l].b, fit.field.levels()[l].b) << l;
  }
  EXPECT_TRUE(loaded.field.trusted_region().half_extent == fit.field.trusted_region().half_extent);
  const Eigen::Vector3d x(0.01, 0.02, 0.31);
  EXPECT_EQ(loaded.field.Evaluate(x).gamma, fit.field.Evaluate(x).gamma);
  EXPECT_EQ(loaded.metadata.at("format"), "glide-distance-field");
  EXPECT_EQ(loaded.metadata.at("units"), "m");
  EXPECT_EQ(loaded.metadata.at("frame"), "base");
  EXPECT_TRUE(loaded.metadata.at("provenance").contains("commit"));
  EXPECT_EQ(loaded.metadata.at("fit").at("support_vectors"), fit.field.size());
  EXPECT_EQ(loaded.metadata.at("training").at("preset"), "paper");
}

// A two-level fit: SmallFit's field plus a fine level of a few Gaussians near the data.
FieldFit TwoLevelFit() {
  FieldFit fit = SmallFit();
  FieldLevel fine;
  fine.support_vectors.resize(3, 4);
  fine.support_vectors << 0.01, -0.02, 0.0, 0.03, 0.0, 0.01, -0.01, 0.02, 0.30, 0.31, 0.29, 0.30;
  fine.coefficients.resize(4);
  fine.coefficients << 0.002, -0.001, 0.0015, -0.0005;
  fine.sigma = 0.01;
  fine.b = 1e-4;
  std::vector<FieldLevel> levels = fit.field.levels();
  levels.push_back(fine);
  fit.field = DistanceField(std::move(levels), fit.field.trusted_region());
  fit.fine_params.push_back({0.01, 0.005, 0.0004});
  return fit;
}

TEST(FieldModel, TwoLevelRoundTripIsExact) {
  const FieldFit fit = TwoLevelFit();
  test::TempDir dir;
  const auto path = dir / "two.model";
  WriteFieldModel(path, fit);
  const FieldModel loaded = ReadFieldModel(path);
  ASSERT_EQ(loaded.field.level_count(), 2u);
  EXPECT_EQ(loaded.field.size(), fit.field.size());
  for (std::size_t l = 0; l < 2; ++l) {
    EXPECT_TRUE(loaded.field.levels()[l].support_vectors == fit.field.levels()[l].support_vectors) << l;
    EXPECT_TRUE(loaded.field.levels()[l].coefficients == fit.field.levels()[l].coefficients) << l;
    EXPECT_EQ(loaded.field.levels()[l].sigma, fit.field.levels()[l].sigma) << l;
    EXPECT_EQ(loaded.field.levels()[l].b, fit.field.levels()[l].b) << l;
  }
  const Eigen::Vector3d x(0.01, 0.0, 0.305);
  EXPECT_EQ(loaded.field.Evaluate(x).gamma, fit.field.Evaluate(x).gamma);
  EXPECT_EQ(loaded.metadata.at("format_version"), kFieldModelVersion);
  EXPECT_EQ(loaded.metadata.at("level_count"), 2);
  // The metadata keeps each level's numbers but not its support vectors.
  EXPECT_EQ(loaded.metadata.at("levels")[1].at("sigma_m"), 0.01);
  EXPECT_FALSE(loaded.metadata.at("levels")[1].contains("support_vectors_m"));
}

// A pieced fit: TwoLevelFit's field as piece 0 plus one gated piece (a wall-like field of two
// Gaussians) whose gate is a box beside the data.
FieldFit PiecedFit() {
  FieldFit fit = TwoLevelFit();
  FieldPiece side;
  FieldLevel level;
  level.support_vectors.resize(3, 2);
  level.support_vectors << 0.06, 0.07, 0.0, 0.01, 0.28, 0.29;
  level.coefficients.resize(2);
  level.coefficients << 0.004, -0.003;
  level.sigma = 0.02;
  level.b = -2e-4;
  side.levels = {level};
  side.gate.center = Eigen::Vector3d(0.065, 0.0, 0.285);
  side.gate.half_extent = Eigen::Vector3d(0.01, 0.05, 0.03);
  fit.field = DistanceField(fit.field.levels(), fit.field.trusted_region(), {side});
  return fit;
}

TEST(FieldModel, PiecedRoundTripIsExact) {
  const FieldFit fit = PiecedFit();
  ASSERT_EQ(fit.field.piece_count(), 2u);
  test::TempDir dir;
  const auto path = dir / "pieces.model";
  WriteFieldModel(path, fit);
  const FieldModel loaded = ReadFieldModel(path);
  ASSERT_EQ(loaded.field.piece_count(), 2u);
  EXPECT_EQ(loaded.field.size(), fit.field.size());
  const DistanceField& a = loaded.field.gated_pieces()[0];
  const DistanceField& b = fit.field.gated_pieces()[0];
  ASSERT_EQ(a.level_count(), 1u);
  EXPECT_TRUE(a.levels()[0].support_vectors == b.levels()[0].support_vectors);
  EXPECT_TRUE(a.levels()[0].coefficients == b.levels()[0].coefficients);
  EXPECT_EQ(a.levels()[0].sigma, b.levels()[0].sigma);
  EXPECT_EQ(a.levels()[0].b, b.levels()[0].b);
  EXPECT_TRUE(a.trusted_region().center == b.trusted_region().center);
  EXPECT_TRUE(a.trusted_region().half_extent == b.trusted_region().half_extent);
  EXPECT_TRUE(a.trusted_region().R_base_box == b.trusted_region().R_base_box);
  // Inside the gate and outside it, the loaded field gives the same numbers bit for bit.
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(0.06, 0.0, 0.29), Eigen::Vector3d(0.01, 0.0, 0.305)}) {
    EXPECT_EQ(loaded.field.Evaluate(x).gamma, fit.field.Evaluate(x).gamma);
    EXPECT_TRUE(loaded.field.Evaluate(x).gradient == fit.field.Evaluate(x).gradient);
  }
  EXPECT_EQ(loaded.metadata.at("format_version"), kFieldModelVersion);
  EXPECT_EQ(loaded.metadata.at("piece_count"), 2);
  EXPECT_FALSE(loaded.metadata.at("pieces")[0].at("levels")[0].contains("support_vectors_m"));
}

TEST(FieldModel, Version2FilesStillLoadAsOnePiece) {
  // A version 2 document (the fuzz seed two-levels.model): levels, no pieces.
  const nlohmann::json v2 = nlohmann::json::parse(R"({
    "format": "glide-distance-field", "format_version": 2, "units": "m", "frame": "base",
    "kernel": {"type": "gaussian"}, "level_count": 2, "support_vector_count": 3,
    "trusted_region": {"R_base_box_row_major": [1, 0, 0, 0, 1, 0, 0, 0, 1], "center_m": [0, 0, 0.1],
                       "half_extent_m": [0.1, 0.1, 0.05], "min_gradient_norm": 0.2},
    "levels": [
      {"sigma_m": 0.03, "b_m": -0.001, "support_vector_count": 2,
       "support_vectors_m": [[0.0, 0.0, 0.1], [0.01, -0.005, 0.102]], "coefficients": [0.5, -0.25]},
      {"sigma_m": 0.01, "b_m": 0.0001, "support_vector_count": 1,
       "support_vectors_m": [[0.005, 0.0, 0.1]], "coefficients": [0.002]}]})");
  const FieldModel model = ParseFieldModel(v2, "v2.model");
  EXPECT_EQ(model.field.piece_count(), 1u);
  EXPECT_EQ(model.field.level_count(), 2u);
  EXPECT_EQ(model.field.size(), 3);
  // Version 3 requires the pieces: the same document labelled 3 is rejected.
  nlohmann::json v3 = v2;
  v3["format_version"] = 3;
  ExpectRejected(v3, "pieces");
}

TEST(FieldModel, RejectsBadPieces) {
  const nlohmann::json good = FieldModelJson(PiecedFit());
  ASSERT_NO_THROW((void)ParseFieldModel(good, "model.json"));
  ASSERT_EQ(good.at("pieces").size(), 1u);
  nlohmann::json doc = good;
  doc["piece_count"] = 1;
  ExpectRejected(doc, "piece_count");
  doc = good;
  doc["pieces"] = 7;
  ExpectRejected(doc, "pieces");
  doc = good;
  doc["pieces"][0] = "side";
  ExpectRejected(doc, "pieces[0]");
  doc = good;
  doc["pieces"][0]["support_vector_count"] = 3;
  ExpectRejected(doc, "pieces[0].support_vector_count");
  doc = good;
  doc["pieces"][0]["level_count"] = 2;
  ExpectRejected(doc, "pieces[0].level_count");
  doc = good;
  doc["pieces"][0]["levels"][0]["coefficients"][1] = nullptr;
  ExpectRejected(doc, "pieces[0].levels[0].coefficients[1]");
  doc = good;
  doc["pieces"][0]["levels"][0]["sigma_m"] = 0.0;
  ExpectRejected(doc, "pieces[0].levels[0].sigma_m");
  doc = good;
  doc["pieces"][0]["levels"][0]["support_vectors_m"][0] = nlohmann::json::array({0.1});
  ExpectRejected(doc, "pieces[0].levels[0].support_vectors_m[0]");
  doc = good;
  doc["pieces"][0].erase("gate");
  ExpectRejected(doc, "gate");
  doc = good;
  doc["pieces"][0]["gate"]["half_extent_m"][1] = -0.01;  // a box whose bounds are out of order
  ExpectRejected(doc, "pieces[0].gate.half_extent_m[1]");
  doc = good;
  doc["pieces"][0]["gate"]["center_m"][2] = nullptr;
  ExpectRejected(doc, "pieces[0].gate.center_m[2]");
  doc = good;
  doc["pieces"][0]["gate"]["R_base_box_row_major"][0] = 2.0;
  ExpectRejected(doc, "pieces[0].gate.R_base_box_row_major");
  doc = good;
  doc["pieces"][0]["gate"]["R_base_box_row_major"].erase(8);
  ExpectRejected(doc, "pieces[0].gate.R_base_box_row_major");
  doc = good;
  doc["support_vector_count"] = doc["support_vector_count"].get<int>() - 2;  // the pieces' not counted
  ExpectRejected(doc, "support_vector_count");
}

TEST(FieldModel, Version1FilesStillLoadAsOneLevel) {
  // A version 1 document: one level, its numbers at the top (the fuzz seed's layout).
  const nlohmann::json v1 = nlohmann::json::parse(R"({
    "format": "glide-distance-field", "format_version": 1, "units": "m", "frame": "base",
    "kernel": {"type": "gaussian", "sigma_m": 0.02, "lambda_per_m2": 1250.0},
    "b_m": -0.001, "support_vector_count": 2,
    "trusted_region": {"R_base_box_row_major": [1, 0, 0, 0, 1, 0, 0, 0, 1], "center_m": [0, 0, 0.1],
                       "half_extent_m": [0.1, 0.1, 0.05], "min_gradient_norm": 0.2},
    "support_vectors_m": [[0.0, 0.0, 0.1], [0.01, -0.005, 0.102]], "coefficients": [0.5, -0.25]})");
  const FieldModel model = ParseFieldModel(v1, "v1.model");
  ASSERT_EQ(model.field.level_count(), 1u);
  EXPECT_EQ(model.field.size(), 2);
  EXPECT_EQ(model.field.sigma(), 0.02);
  EXPECT_EQ(model.field.b(), -0.001);
  const Eigen::Vector3d x(0.005, 0.0, 0.1);
  const double expected = 0.5 * std::exp(-1250.0 * 0.005 * 0.005) -
                          0.25 * std::exp(-1250.0 * (0.005 * 0.005 + 0.005 * 0.005 + 0.002 * 0.002)) - 0.001;
  EXPECT_NEAR(model.field.EvaluateReference(x).gamma, expected, 1e-15);
  EXPECT_FALSE(model.metadata.contains("coefficients"));
  nlohmann::json bad = v1;
  bad["coefficients"][1] = nullptr;
  ExpectRejected(bad, "coefficients[1]");
  bad = v1;
  bad["kernel"]["sigma_m"] = 0.0;
  ExpectRejected(bad, "kernel.sigma_m");
}

TEST(FieldModel, RejectsWrongVersionSizesNaNAndForeignFiles) {
  const nlohmann::json good = FieldModelJson(TwoLevelFit());
  ASSERT_NO_THROW((void)ParseFieldModel(good, "model.json"));
  ASSERT_EQ(good.at("levels").size(), 2u);

  nlohmann::json doc = good;
  doc["format_version"] = 5;
  ExpectRejected(doc, "version");
  doc["format_version"] = "2";
  ExpectRejected(doc, "version");

  // Every level is checked, the fine one as well as the first.
  for (int l = 0; l < 2; ++l) {
    const std::string at = "levels[" + std::to_string(l) + "].";
    doc = good;
    doc["levels"][l]["coefficients"].erase(0);
    ExpectRejected(doc, at + "coefficients");

    doc = good;
    doc["levels"][l]["support_vector_count"] = doc["levels"][l]["support_vector_count"].get<int>() + 1;
    ExpectRejected(doc, at + "support_vector_count");

    doc = good;
    doc["levels"][l]["coefficients"][3] = nullptr;  // what a NaN becomes when JSON is written
    ExpectRejected(doc, at + "coefficients[3]");

    doc = good;
    doc["levels"][l]["support_vectors_m"][1] = nlohmann::json::array({0.1, 0.2});
    ExpectRejected(doc, at + "support_vectors_m[1]");

    doc = good;
    doc["levels"][l]["sigma_m"] = -0.1;
    ExpectRejected(doc, at + "sigma_m");

    doc = good;
    doc["levels"][l].erase("b_m");
    ExpectRejected(doc, "b_m");
  }

  doc = good;
  doc["support_vector_count"] = doc["support_vector_count"].get<int>() + 1;
  ExpectRejected(doc, "support_vector_count");

  doc = good;
  doc["level_count"] = 3;
  ExpectRejected(doc, "level_count");

  doc = good;
  doc["levels"] = nlohmann::json::array();
  ExpectRejected(doc, "levels");

  doc = good;
  doc["levels"][1] = 7;
  ExpectRejected(doc, "levels[1]");

  doc = good;
  doc["format"] = "something-else";
  ExpectRejected(doc, "not a glide distance-field model");

  test::TempDir dir;
  {
    std::ofstream out(dir / "nan.model");
    std::string text = good.dump();
    const auto at = text.find("\"b_m\":");
    ASSERT_NE(at, std::string::npos);
    text.replace(at, text.find(',', at) - at, "\"b_m\":NaN");
    out << text;
  }
  EXPECT_THROW((void)ReadFieldModel(dir / "nan.model"), InputError);
  EXPECT_THROW((void)ReadFieldModel(dir / "missing.model"), InputError);
}

TEST(FieldFit, BadInputIsAClearError) {
  FitOptions options;
  options.preset = FieldPreset::kPaper;
  SurfaceCloud few;
  few.points = Eigen::Matrix3Xd::Random(3, 5);
  few.normals = Eigen::Matrix3Xd::Zero(3, 5);
  few.normals.row(2).setOnes();
  EXPECT_THROW((void)FitDistanceField(few, options, "few.csv"), InputError);

  SurfaceCloud same;
  same.points = Eigen::Matrix3Xd::Constant(3, 100, 0.3);
  same.normals = Eigen::Matrix3Xd::Zero(3, 100);
  same.normals.row(2).setOnes();
  try {
    (void)FitDistanceField(same, options, "same.csv");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("within 1 mm"), std::string::npos) << e.what();
  }

  SurfaceCloud nan = test::SampleShape(test::PlaneShape(), 0.02, 0.001, 1u);
  nan.points(1, 7) = NAN;
  try {
    (void)FitDistanceField(nan, options, "nan.csv");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("point 7"), std::string::npos) << e.what();
  }

  SurfaceCloud no_normals = test::SampleShape(test::PlaneShape(), 0.02, 0.001, 1u);
  no_normals.normals.resize(3, 0);
  EXPECT_THROW((void)FitDistanceField(no_normals, options, "bare.csv"), InputError);

  const SurfaceCloud ok = test::SampleShape(test::PlaneShape(), 0.02, 0.001, 1u);
  FitOptions bad = options;
  bad.sigma = -1.0;
  EXPECT_THROW((void)FitDistanceField(ok, bad, "ok.csv"), InputError);
  bad = options;
  bad.offsets = {0.0};
  EXPECT_THROW((void)FitDistanceField(ok, bad, "ok.csv"), InputError);
  bad = options;
  bad.time_budget_s = 0.0;
  EXPECT_THROW((void)FitDistanceField(ok, bad, "ok.csv"), InputError);
  EXPECT_THROW((void)ParseFieldPreset("fast"), InputError);
}

}  // namespace
}  // namespace glide
