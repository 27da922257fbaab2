// The verdict over a metric table (report::JudgeMetrics), shared by `glide report` and
// `glide run`, and the table's order in report.html.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "apps/report/html_report.h"

namespace glide::report {
namespace {

std::vector<MetricRow> Rows() {
  return {
      {"field.support_vectors", 120.0, "informational", std::nullopt, true},
      {"vs_truth.band_rms_m", 0.0004, "band", 0.001, true},
      {"control.force_rms_error_N", 0.96, "rms", 0.5, true},
      {"plan.reached", 0.0, "reached", 1.0, false},
      {"control.force_max_abs_error_N", std::numeric_limits<double>::quiet_NaN(), "max", 1.5, true},
  };
}

TEST(Verdict, JudgesEveryThresholdedRowAndCountsAMissingValueAsAFailure) {
  const Verdict verdict = JudgeMetrics(Rows());
  EXPECT_EQ(verdict.thresholded, 4);
  EXPECT_EQ(verdict.passed, 1);
  EXPECT_FALSE(verdict.AllPass());
  EXPECT_FALSE(verdict.pass.contains("field.support_vectors"));
  EXPECT_TRUE(verdict.pass["vs_truth.band_rms_m"].get<bool>());
  EXPECT_FALSE(verdict.pass["control.force_rms_error_N"].get<bool>());
  EXPECT_FALSE(verdict.pass["plan.reached"].get<bool>());
  EXPECT_FALSE(verdict.pass["control.force_max_abs_error_N"].get<bool>());
  EXPECT_EQ(verdict.Summary(),
            "FAIL: 3 of 4 thresholded metrics fail (control.force_rms_error_N 0.96 > 0.5, plan.reached 0 < 1, "
            "control.force_max_abs_error_N n/a > 1.5)");
}

TEST(Verdict, PassesWhenEveryThresholdedRowPasses) {
  std::vector<MetricRow> rows = Rows();
  rows.erase(rows.begin() + 2, rows.end());
  const Verdict verdict = JudgeMetrics(rows);
  EXPECT_TRUE(verdict.AllPass());
  EXPECT_EQ(verdict.Summary(), "PASS: 1 of 1 thresholded metrics pass");
}

TEST(Verdict, TheReportTableListsTheFailingRowsFirstInTheirOrder) {
  HtmlReport page;
  page.title = "t";
  page.metrics = Rows();
  const std::string html = RenderHtml(page, HtmlOptions{std::string("plotly.min.js")});
  const auto at = [&](const std::string& key) { return html.find("<code>" + key + "</code>"); };
  EXPECT_LT(at("control.force_rms_error_N"), at("plan.reached"));
  EXPECT_LT(at("plan.reached"), at("control.force_max_abs_error_N"));
  EXPECT_LT(at("control.force_max_abs_error_N"), at("field.support_vectors"));
  EXPECT_LT(at("field.support_vectors"), at("vs_truth.band_rms_m"));
}

}  // namespace
}  // namespace glide::report
