#include "io/version.h"

namespace glide {

nlohmann::json Provenance(const nlohmann::json& options, const nlohmann::json& seeds) {
  return {{"version", GlideVersion()}, {"commit", GlideCommit()}, {"options", options}, {"seeds", seeds}};
}

}  // namespace glide
