// Accuracy of the fitted distance field against analytic ground truth: RMS of Gamma minus the true signed distance within 1 cm of the surface, the
// trusted fraction and the 95th-percentile normal error, for --preset auto and paper.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include "surface/svr_fit.h"
#include "tests/surface/field_test_shapes.h"

namespace glide {
namespace {

struct Accuracy {
  double rms_m = 0.0;
  double trusted = 0.0;
  double normal_p95_deg = 0.0;
};

Accuracy Measure(const DistanceField& field, const test::Probes& probes) {
  Accuracy a;
  double sum2 = 0.0;
  int ok = 0;
  std::vector<double> angles;
  for (Eigen::Index i = 0; i < probes.x.cols(); ++i) {
    const FieldSample s = field.Evaluate(probes.x.col(i));
    sum2 += (s.gamma - probes.distance[i]) * (s.gamma - probes.distance[i]);
    if (s.status == FieldStatus::kOk) ++ok;
    angles.push_back(std::acos(std::clamp(s.normal.dot(probes.normal.col(i)), -1.0, 1.0)) * 180.0 / std::numbers::pi);
  }
  std::sort(angles.begin(), angles.end());
  a.rms_m = std::sqrt(sum2 / static_cast<double>(probes.x.cols()));
  a.trusted = static_cast<double>(ok) / static_cast<double>(probes.x.cols());
  a.normal_p95_deg = angles[static_cast<std::size_t>(0.95 * static_cast<double>(angles.size() - 1))];
  return a;
}

class FieldAccuracy : public ::testing::TestWithParam<int> {};

test::AnalyticShape ShapeFor(int i) {
  switch (i) {
    case 0: return test::PlaneShape();
    case 1: return test::SphereCapShape();
    default: return test::WaveShape();
  }
}

TEST_P(FieldAccuracy, AutoPresetMeetsTheAccuracyTargetsPaperPresetReportedBeside) {
  const test::AnalyticShape shape = ShapeFor(GetParam());
  const SurfaceCloud cloud = test::SampleShape(shape, 0.004, 0.0015, 7u + static_cast<unsigned>(GetParam()));
  const test::Probes probes = test::ProbeShape(shape, 2000, 99u);

  spdlog::set_level(spdlog::level::debug);
  FitOptions options;
  options.preset = FieldPreset::kAuto;
  options.time_budget_s = 10.0;  // nominal seconds: a deterministic work budget
  options.max_points = 800;  // keeps the fits near a second or two each (on a quiet machine)
  const FieldFit fit = FitDistanceField(cloud, options, shape.name);
  const Accuracy a = Measure(fit.field, probes);

  FitOptions paper_options;
  paper_options.preset = FieldPreset::kPaper;
  paper_options.max_points = 800;
  const FieldFit paper = FitDistanceField(cloud, paper_options, shape.name);
  const Accuracy p = Measure(paper.field, probes);

  std::printf("[ %s ] auto: sigma %.3f C %.3g eps %.4f off %.3f | %ld SV, fit %.2f s (total %.2f s, %zu cand.) | "
              "RMS %.3f mm, trusted %.1f %%, normal p95 %.2f deg | noise est %.2f mm\n",
              shape.name.c_str(), fit.params.sigma, fit.params.C, fit.params.epsilon, fit.offsets.front(),
              static_cast<long>(fit.field.size()), fit.stats.fit_time_s, fit.stats.total_time_s,
              fit.stats.candidates.size(), a.rms_m * 1e3, a.trusted * 100, a.normal_p95_deg,
              fit.stats.scale.noise * 1e3);
  std::printf("[ %s ] paper: %ld SV, fit %.2f s | RMS %.3f mm, trusted %.1f %%, normal p95 %.2f deg\n",
              shape.name.c_str(), static_cast<long>(paper.field.size()), paper.stats.fit_time_s, p.rms_m * 1e3,
              p.trusted * 100, p.normal_p95_deg);

  EXPECT_LE(a.rms_m, 0.001) << shape.name;
  EXPECT_GE(a.trusted, 0.99) << shape.name;
  EXPECT_LE(a.normal_p95_deg, 5.0) << shape.name;
  // The gap is the point of auto: the paper preset's 1 cm tube is far coarser.
  EXPECT_GT(p.rms_m, a.rms_m) << shape.name;
}

INSTANTIATE_TEST_SUITE_P(Shapes, FieldAccuracy, ::testing::Values(0, 1, 2),
                         [](const auto& p) { return ShapeFor(p.param).name; });

}  // namespace
}  // namespace glide
