#pragma once
// Internal: the per-format cloud readers and writers behind ReadCloud / WriteCloud.

#include <filesystem>

#include "io/geometry.h"

namespace glide::internal {

SurfaceCloud ReadCloudPly(const std::filesystem::path& path);
void WriteCloudPly(const std::filesystem::path& path, const SurfaceCloud& cloud);
SurfaceCloud ReadCloudPcd(const std::filesystem::path& path);
void WriteCloudPcd(const std::filesystem::path& path, const SurfaceCloud& cloud);

}  // namespace glide::internal
