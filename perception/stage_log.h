#pragma once
// glide::internal: records and logs how many points a perception stage kept.

#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include "perception/perception.h"

namespace glide::internal {

inline void RecordStage(std::vector<StageCount>& stages, const std::string& stage, long long kept) {
  stages.push_back({stage, kept});
  spdlog::info("perceive: {:<18} kept {} points", stage, kept);
}

}  // namespace glide::internal
