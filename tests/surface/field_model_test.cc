// The model file: round trip, and each kind of damage rejected with a clear InputError.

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
  EXPECT_TRUE(loaded.field.support_vectors() == fit.field.support_vectors());
  EXPECT_TRUE(loaded.field.coefficients() == fit.field.coefficients());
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

TEST(FieldModel, RejectsWrongVersionSizesNaNAndForeignFiles) {
  const nlohmann::json good = FieldModelJson(SmallFit());
  ASSERT_NO_THROW((void)ParseFieldModel(good, "model.json"));

  nlohmann::json doc = good;
  doc["format_version"] = 2;
  ExpectRejected(doc, "version");

  doc = good;
  doc["coefficients"].erase(0);
  ExpectRejected(doc, "coefficients");

  doc = good;
  doc["support_vector_count"] = doc["support_vector_count"].get<int>() + 1;
  ExpectRejected(doc, "support_vector_count");

  doc = good;
  doc["coefficients"][3] = nullptr;  // what a NaN becomes when JSON is written
  ExpectRejected(doc, "coefficients[3]");

  doc = good;
  doc["support_vectors_m"][1] = nlohmann::json::array({0.1, 0.2});
  ExpectRejected(doc, "support_vectors_m[1]");

  doc = good;
  doc["kernel"]["sigma_m"] = -0.1;
  ExpectRejected(doc, "sigma");

  doc = good;
  doc["format"] = "something-else";
  ExpectRejected(doc, "not a glide distance-field model");

  test::TempDir dir;
  {
    std::ofstream out(dir / "nan.model");
    std::string text = good.dump();
    const auto at = text.find("\"b_m\":");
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
