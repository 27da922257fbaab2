// `glide fit` and `glide field eval` end to end on a cloud file, and their exit codes on bad input.

#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "io/formats.h"
#include "surface/field_model.h"
#include "tests/support/test_support.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

TEST(FieldCli, FitThenEvalOnACloudFile) {
  test::TempDir dir;
  const test::AnalyticShape cap = test::SphereCapShape();
  WriteCloud(dir / "cap.csv", test::SampleShape(cap, 0.008, 0.001, 5u));
  const auto fit = test::RunGlide({"fit", (dir / "cap.csv").string(), "--out", (dir / "cap.field").string(),
                                   "--sigma", "0.1", "--C", "10", "--epsilon", "0.002", "--offset", "0.01",
                                   "--max-points", "300"});
  ASSERT_EQ(fit.exit_code, 0) << fit.err;
  EXPECT_NE(fit.out.find("support vectors"), std::string::npos) << fit.out;
  EXPECT_NE(fit.out.find("validation RMS"), std::string::npos) << fit.out;
  EXPECT_NE(fit.out.find("fit time"), std::string::npos) << fit.out;

  Eigen::Matrix3Xd q(3, 3);
  q.col(0) = cap.Point(0.0, 0.0);
  q.col(1) = cap.Point(0.02, 0.01) + 0.005 * cap.Normal(0.02, 0.01);
  q.col(2) = Eigen::Vector3d(1.0, 1.0, 1.0);  // far outside the data
  WritePointsCsv(dir / "q.csv", q);
  const auto eval = test::RunGlide({"field", "eval", "--model", (dir / "cap.field").string(), "--points",
                                    (dir / "q.csv").string(), "--out", (dir / "f.csv").string()});
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  std::istringstream in(test::ReadText(dir / "f.csv"));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "x,y,z,gamma,nx,ny,nz,valid");
  double v[8];
  char comma;
  for (int row = 0; row < 3; ++row) {
    ASSERT_TRUE(std::getline(in, line));
    std::istringstream r(line);
    for (int c = 0; c < 8; ++c) {
      r >> v[c];
      if (c < 7) r >> comma;
    }
    if (row == 0) {
      EXPECT_NEAR(v[3], 0.0, 0.002);
      EXPECT_GT(v[6], 0.99);  // normal up at the cap's top
      EXPECT_EQ(v[7], 1.0);
    } else if (row == 1) {
      EXPECT_NEAR(v[3], 0.005, 0.002);
      EXPECT_EQ(v[7], 1.0);
    } else {
      EXPECT_EQ(v[7], 0.0);
    }
  }
}

// auto splits a capture with a seen wall into pieces by default; --one-piece keeps one field.
TEST(FieldCli, AutoSplitsTheMirrorCaptureUnlessOnePieceIsAsked) {
  test::TempDir dir;
  const std::string capture = (test::SourceDir() / "datasets" / "mirror").string();
  const auto split = test::RunGlide({"fit", capture, "--out", (dir / "split.model").string(), "--time-budget", "2"});
  ASSERT_EQ(split.exit_code, 0) << split.err;
  EXPECT_NE(split.out.find("split into face and wall sides: kept (2 pieces"), std::string::npos) << split.out;
  const FieldModel pieced = ReadFieldModel(dir / "split.model");
  EXPECT_EQ(pieced.field.piece_count(), 2u);
  EXPECT_EQ(pieced.metadata.at("training").at("split_pieces"), true);

  const auto one = test::RunGlide(
      {"fit", capture, "--out", (dir / "one.model").string(), "--time-budget", "2", "--one-piece"});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_EQ(one.out.find("split into face and wall sides"), std::string::npos) << one.out;
  const FieldModel single = ReadFieldModel(dir / "one.model");
  EXPECT_EQ(single.field.piece_count(), 1u);
  EXPECT_EQ(single.metadata.at("training").at("split_pieces"), false);
}

TEST(FieldCli, BadInputExitsTwoWithoutOutput) {
  test::TempDir dir;
  {
    std::ofstream out(dir / "few.csv");
    out << "x,y,z,nx,ny,nz\n0,0,0,0,0,1\n0.01,0,0,0,0,1\n";
  }
  const auto few = test::RunGlide({"fit", (dir / "few.csv").string(), "--out", (dir / "m.field").string()});
  EXPECT_EQ(few.exit_code, 2);
  EXPECT_NE(few.err.find("few.csv"), std::string::npos) << few.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.field"));

  const auto preset = test::RunGlide({"fit", (dir / "few.csv").string(), "--out", (dir / "m.field").string(),
                                      "--preset", "fast"});
  EXPECT_EQ(preset.exit_code, 2);

  {
    std::ofstream out(dir / "bad.field");
    out << "{\"format\": \"glide-distance-field\", \"format_version\": 9}";
  }
  {
    std::ofstream out(dir / "q.csv");
    out << "x,y,z\n0,0,0\n";
  }
  const auto eval = test::RunGlide({"field", "eval", "--model", (dir / "bad.field").string(), "--points",
                                    (dir / "q.csv").string(), "--out", (dir / "f.csv").string()});
  EXPECT_EQ(eval.exit_code, 2);
  EXPECT_NE(eval.err.find("version"), std::string::npos) << eval.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "f.csv"));
}

}  // namespace
}  // namespace glide
