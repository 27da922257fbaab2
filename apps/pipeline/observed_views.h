#pragma once
// The observed space of a field fitted to a capture's perceived points: free space carved
// along every view's rays (a multi-view capture's with their refined poses), the shell above
// the surface for taught contacts and clouds.

#include "io/capture.h"
#include "perception/perception.h"
#include "surface/distance_field.h"

namespace glide {

/// Attaches the observed space of `field` (fitted to perceived.cloud, noise estimate
/// `noise_m`). `capture`: the depth capture the points were perceived from, or null.
void AttachCaptureObservedSpace(DistanceField& field, const PerceptionResult& perceived, double noise_m,
                                const Capture* capture);

}  // namespace glide
