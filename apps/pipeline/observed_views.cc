#include "apps/pipeline/observed_views.h"

#include <vector>

#include "surface/observed_space.h"

namespace glide {

void AttachCaptureObservedSpace(DistanceField& field, const PerceptionResult& perceived, double noise_m,
                                const Capture* capture) {
  if (capture == nullptr || capture->views.empty()) {
    AttachObservedSpace(field, perceived.cloud, noise_m, capture, perceived.depth ? &*perceived.depth : nullptr);
    return;
  }
  std::vector<DepthView> views;
  views.reserve(perceived.views.size());
  for (const PerceivedView& v : perceived.views) views.push_back(DepthView{v.depth, ObservingCamera{v.camera, v.T_base_camera}});
  AttachObservedSpace(field, perceived.cloud, noise_m, views);
}

}  // namespace glide
