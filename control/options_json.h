#pragma once
// The controller's and the contact simulation's options as JSON, for the provenance of the
// files a run writes (run.json, force.json, metrics.json, trajectory.json): every field of
// each struct under its own name with its unit, nested structs as nested objects, 6-vectors
// and the force axes as arrays in the order x, y, z, rx, ry, rz.

#include <nlohmann/json.hpp>

#include "control/contact_simulation.h"
#include "control/controller.h"

namespace glide::control {

nlohmann::json ToJson(const AdmittanceGains& gains);    // m, b, k, ki
nlohmann::json ToJson(const PlantModel& plant);
nlohmann::json ToJson(const ProtectionOptions& protection);
nlohmann::json ToJson(const ContactOptions& contact);
/// `kind` (ControllerName), `period_s`, `gains`, `force_axes`, `plant`,
/// `enforce_stability_bound`, `protection`, `contact`.
nlohmann::json ToJson(const ControllerOptions& options);

nlohmann::json ToJson(const EnvironmentOptions& environment);
nlohmann::json ToJson(const RobotOptions& robot);
nlohmann::json ToJson(const SensorOptions& sensor);  // nan_from, stale_from: null when unset
/// `environment`, `robot`, `sensor`.
nlohmann::json ToJson(const SimulationOptions& options);

}  // namespace glide::control
