// The record of glide run's options (RunOptions::ToJson), composed from each nested
// struct's own ToJson.

#include "apps/pipeline/run.h"
#include "control/options_json.h"
#include "planning/plan_summary.h"

namespace glide {

nlohmann::json RunOptions::ToJson() const {
  using nlohmann::json;
  const auto point = [](const std::optional<Eigen::Vector3d>& p) {
    return p ? json::array({p->x(), p->y(), p->z()}) : json(nullptr);
  };
  json perception_json = perception.ToJson();
  perception_json["voxel_size_m"] = perception.voxel_size;
  perception_json["plane_distance_m"] = perception.plane_distance;
  json lmds_json = glide::ToJson(lmds);
  lmds_json["kappa"] = lmds.kappa;
  lmds_json["v"] = lmds.v;
  json simulation_json = control::ToJson(simulation);
  simulation_json["stiffness_N_per_m"] = simulation.environment.stiffness;
  simulation_json["noise_N"] = simulation.sensor.noise_std;
  simulation_json["seed"] = simulation.sensor.seed;
  return {{"from", point(from)},
          {"to", point(to)},
          {"points", points.ToJson()},
          {"tool_radius_m", tool_radius ? json(*tool_radius) : json(nullptr)},
          {"truth", truth ? json(truth->string()) : json(nullptr)},
          {"overwrite", overwrite},
          {"perception", std::move(perception_json)},
          {"fit", fit.ToJson()},
          {"reconstruction", reconstruction.ToJson()},
          {"metrics", metrics.ToJson()},
          {"lmds", std::move(lmds_json)},
          {"integration", glide::ToJson(integration)},
          {"gate", glide::ToJson(gate)},
          {"controller", control::ToJson(controller)},
          {"simulation", std::move(simulation_json)},
          {"loop", loop.ToJson()},
          {"region", region.empty() ? json(nullptr) : json(region)},
          {"coverage", coverage.ToJson()},
          {"program", program.ToJson()}};
}

}  // namespace glide
