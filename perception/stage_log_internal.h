#pragma once
// glide::internal: records and logs how many points a perception stage kept, and how long
// it took since the previous stage.

#include <chrono>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include "perception/perception.h"

namespace glide::internal {

class StageRecorder {
 public:
  explicit StageRecorder(std::vector<StageCount>& stages) : stages_(stages), last_(Clock::now()) {}
  void operator()(const std::string& stage, long long kept) {
    const auto now = Clock::now();
    const double seconds = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    stages_.push_back({stage, kept, seconds});
    spdlog::info("perceive: {:<18} kept {:>7} points ({:.1f} ms)", stage, kept, 1e3 * seconds);
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::vector<StageCount>& stages_;
  Clock::time_point last_;
};

}  // namespace glide::internal
