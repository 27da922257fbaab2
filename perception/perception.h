#pragma once
// perception/: from a depth frame, a cloud file or taught contacts to surface points with
// outward unit normals in the base frame (docs/perception.md).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/capture.h"
#include "io/geometry.h"

namespace glide {

/// Every option of perception, with its default. (The perception work fills this in.)
struct PerceptionOptions {
  double voxel_size = 0.004;          // [m] output spacing
  double contact_force_threshold = 3.0;  // [N] taught contacts: rows below are out of contact
  double tool_radius = 0.0;           // [m] taught contacts: ball tool radius
};

/// How many points one stage kept.
struct StageCount {
  std::string stage;
  long long kept = 0;
};

struct PerceptionResult {
  SurfaceCloud cloud;               // unorganized, with normals, base frame
  std::vector<StageCount> stages;   // in order
};

/// Depth frame to surface points. @throws InputError (all-zero frame, no plane, no cluster).
PerceptionResult PerceiveCapture(const Capture& capture, const PerceptionOptions& options);
/// Cloud file contents (organized or not) to surface points.
PerceptionResult PerceiveCloud(const SurfaceCloud& cloud, const PerceptionOptions& options);
/// Taught contacts to surface points. @throws InputError if no row is in contact.
PerceptionResult PerceiveContacts(const std::vector<ContactSample>& contacts, const PerceptionOptions& options);

}  // namespace glide
