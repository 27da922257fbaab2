#include "planning/program.h"

namespace glide {
namespace {

void CheckNumber(double value, const char* name, bool allow_zero) {
  if (!std::isfinite(value) || value < 0.0 || (!allow_zero && value == 0.0)) {
    throw InputError(fmt::format("program: {} = {}; expected a finite number {} 0", name, value,
                                 allow_zero ? ">=" : ">"));
  }
}

}  // namespace

void ProgramOptions::Validate() const {
  CheckNumber(feed, "feed", false);
  CheckNumber(lead, "lead", false);
  CheckNumber(start_height, "start_height", false);
  CheckNumber(retract_height, "retract_height", true);
  CheckNumber(retract_speed, "retract_speed", false);
  if (!(feed_headroom > 1.0) || !std::isfinite(feed_headroom)) {
    throw InputError(fmt::format("program: feed_headroom = {}; expected a finite number > 1 (the tool must be able "
                                 "to catch up with the attractor)",
                                 feed_headroom));
  }
}

nlohmann::json ProgramOptions::ToJson() const {
  return {{"feed_m_per_s", feed},
          {"lead_m", lead},
          {"start_height_m", start_height},
          {"feed_headroom", feed_headroom},
          {"retract_height_m", retract_height},
          {"retract_speed_m_per_s", retract_speed}};
}

PathAttractor::PathAttractor(const CoveragePath& path, const ProgramOptions& options)
    : path_(&path), options_(options) {
  options_.Validate();
  if (path.points.size() < 2 || path.arc_length.size() != path.points.size() ||
      path.phases.size() != path.points.size()) {
    throw InputError("program: the coverage path needs at least two vertices, each with its arc length and phase");
  }
  target_ = path.points.front();
}

const Eigen::Vector3d& PathAttractor::Advance(const Eigen::Vector3d& x, double height, double dt) noexcept {
  if (!started_) {
    if ((x - target_).norm() > options_.lead || !(std::abs(height) <= options_.start_height)) return target_;
    started_ = true;
  }
  if ((x - target_).norm() > options_.lead || at_end()) return target_;
  const std::vector<double>& s = path_->arc_length;
  s_ = std::min(s.back(), s_ + options_.feed * dt);
  while (segment_ + 2 < s.size() && s[segment_ + 1] <= s_) ++segment_;
  const double span = s[segment_ + 1] - s[segment_];
  const double f = span > 0.0 ? std::clamp((s_ - s[segment_]) / span, 0.0, 1.0) : 1.0;
  target_ = path_->points[segment_] + f * (path_->points[segment_ + 1] - path_->points[segment_]);
  return target_;
}

TrajectoryPhase PathAttractor::phase() const noexcept {
  if (!started_) return TrajectoryPhase::kApproach;
  // A segment is a turn when its far vertex is (the turn's vertices are the turn's own).
  return path_->phases[std::min(segment_ + 1, path_->phases.size() - 1)];
}

LmdsOptions ProgramLmdsOptions(LmdsOptions lmds, const ProgramOptions& program) {
  lmds.feed = program.feed_headroom * program.feed;
  return lmds;
}

}  // namespace glide
