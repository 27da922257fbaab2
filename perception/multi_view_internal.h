#pragma once
// The registration step of PerceiveViews, for its tests.

#include "io/geometry.h"
#include "perception/perception.h"

namespace glide::internal {

/// Registers `source` (a view's points, base frame, recorded pose) onto `target` (the views
/// before it) as docs/perception.md, "Multi-view captures", says: fills view.correction,
/// pinned_directions, overlap figures and refined, or view.note when refused.
void RegisterView(const SurfaceCloud& source, const SurfaceCloud& target, const PerceptionOptions& options,
                  PerceivedView& view);

}  // namespace glide::internal
