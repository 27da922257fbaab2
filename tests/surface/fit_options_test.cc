// ValidateFitOptions: every fit option checked on its own, the message naming the option.
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "io/error.h"
#include "surface/svr_fit.h"

namespace glide {
namespace {

void ExpectRefused(const std::function<void(FitOptions&)>& set, const std::string& option) {
  FitOptions options;
  set(options);
  try {
    ValidateFitOptions(options);
    ADD_FAILURE() << option << ": accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(option + " ", 0), 0u) << e.what();
  }
}

TEST(ValidateFitOptions, AcceptsTheDefaultsAndEachOverrideInRange) {
  FitOptions options;
  EXPECT_NO_THROW(ValidateFitOptions(options));
  options.sigma = 0.03;
  options.C = 10.0;
  options.epsilon = 0.0;
  options.fine_sigma = 0.01;
  options.offsets = {0.01, 0.02};
  options.shell_heights = std::vector<double>{};
  EXPECT_NO_THROW(ValidateFitOptions(options));
}

TEST(ValidateFitOptions, RefusesANegativeZeroOrNonFiniteValueNamingItsOption) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  ExpectRefused([](FitOptions& o) { o.sigma = -1.0; }, "--sigma");
  ExpectRefused([&](FitOptions& o) { o.sigma = nan; }, "--sigma");
  ExpectRefused([](FitOptions& o) { o.C = 0.0; }, "--C");
  ExpectRefused([&](FitOptions& o) { o.epsilon = inf; }, "--epsilon");
  ExpectRefused([](FitOptions& o) { o.fine_sigma = 0.0; }, "--fine-sigma");
  ExpectRefused([](FitOptions& o) { o.offsets = {0.01, -0.01}; }, "--offset");
  ExpectRefused([](FitOptions& o) { o.shell_heights = std::vector<double>{0.0}; }, "--shell");
  ExpectRefused([](FitOptions& o) { o.time_budget_s = 0.0; }, "--time-budget");
  ExpectRefused([](FitOptions& o) { o.max_points = 5; }, "--max-points");
  ExpectRefused([&](FitOptions& o) { o.min_gradient_norm = nan; }, "--min-gradient-norm");
}

TEST(ValidateFitOptions, RefusesAFineSigmaWithoutAFineLevel) {
  FitOptions options;
  options.fine_sigma = 0.01;
  options.fine_levels = false;
  EXPECT_THROW(ValidateFitOptions(options), InputError);
}

}  // namespace
}  // namespace glide
