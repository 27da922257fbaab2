#pragma once

#include <nlohmann/json.hpp>

namespace glide {

/// glide's version (CMake project version).
const char* GlideVersion();
/// Git commit the binary was built from ("unknown" outside a checkout; "-dirty" if modified).
const char* GlideCommit();

/// The provenance block every output JSON carries: {"version", "commit", "options", "seeds"}.
nlohmann::json Provenance(const nlohmann::json& options, const nlohmann::json& seeds = nlohmann::json::object());

}  // namespace glide
