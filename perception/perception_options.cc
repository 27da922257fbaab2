#include <cmath>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "io/error.h"
#include "perception/perception.h"

namespace glide {
namespace {

void RequireRange(double value, double low, double high, const std::string& name, const std::string& expected) {
  if (!std::isfinite(value) || value < low || value > high) {
    throw InputError(fmt::format("perception option {} = {} is out of range (expected {})", name, value, expected));
  }
}

void RequireFinite(const std::optional<Eigen::Vector3d>& v, const std::string& name) {
  if (v && !v->allFinite()) throw InputError(fmt::format("perception option {} has a non-finite coordinate", name));
}

nlohmann::json PointJson(const std::optional<Eigen::Vector3d>& p) {
  if (!p) return nullptr;
  return nlohmann::json::array({p->x(), p->y(), p->z()});
}

}  // namespace

void PerceptionOptions::Validate() const {
  const PerceptionOptions& o = *this;
  RequireFinite(o.roi_min, "roi_min");
  RequireFinite(o.roi_max, "roi_max");
  RequireFinite(o.seed, "seed");
  RequireFinite(o.viewpoint, "viewpoint");
  if (o.roi_min.has_value() != o.roi_max.has_value()) {
    throw InputError("perception options roi_min and roi_max: give both corners of the box or neither");
  }
  if (o.roi_min && ((*o.roi_max - *o.roi_min).array() <= 0.0).any()) {
    throw InputError(fmt::format("perception option roi: roi_min ({}, {}, {}) must be below roi_max ({}, {}, {}) on every axis",
                                 o.roi_min->x(), o.roi_min->y(), o.roi_min->z(), o.roi_max->x(), o.roi_max->y(),
                                 o.roi_max->z()));
  }
  o.fusion.Validate();
  RequireRange(o.registration_max_distance, 1e-4, 0.5, "registration_max_distance", "1e-4 to 0.5 m");
  RequireRange(o.registration_max_correction, 0.0, 1.0, "registration_max_correction", "0 to 1 m");
  RequireRange(o.registration_max_rotation_deg, 0.0, 90.0, "registration_max_rotation_deg", "0 to 90 degrees");
  RequireRange(o.edge_jump_ratio, 0.0, 1.0, "edge_jump_ratio", "0 (off) to 1, a relative depth jump");
  RequireRange(o.plane_distance, 1e-5, 1.0, "plane_distance", "1e-5 to 1 m");
  RequireRange(o.min_plane_fraction, 0.0, 1.0, "min_plane_fraction", "0 to 1");
  RequireRange(o.min_table_majority, 0.0, 1.0, "min_table_majority", "0 to 1");
  RequireRange(o.plane_max_iterations, 1, 1e6, "plane_max_iterations", "1 to 1e6");
  RequireRange(o.plane_sample_points, 3, 1e8, "plane_sample_points", "at least 3");
  RequireRange(o.cluster_tolerance, 1e-5, 1.0, "cluster_tolerance", "1e-5 to 1 m");
  RequireRange(o.min_cluster_points, 1, 1e9, "min_cluster_points", "at least 1");
  RequireRange(o.outlier_neighbours, 0, 1000, "outlier_neighbours", "0 (off) to 1000");
  RequireRange(o.outlier_stddev, 0.0, 100.0, "outlier_stddev", "0 to 100");
  RequireRange(o.voxel_size, 0.0, 1.0, "voxel_size", "0 (off) to 1 m");
  if (o.voxel_size > 0.0 && o.voxel_size < 1e-4) {
    throw InputError(fmt::format("perception option voxel_size = {} is too small (expected 0 or at least 1e-4 m)", o.voxel_size));
  }
  RequireRange(o.normal_smoothing_px, 1.0, 200.0, "normal_smoothing_px", "1 to 200 px");
  RequireRange(o.rim_px, 0, 20, "rim_px", "0 (keep the rim) to 20 px");
  RequireRange(o.normal_neighbours, 3, 1000, "normal_neighbours", "3 to 1000");
  RequireRange(o.max_surface_variation, 0.0, 1.0 / 3.0, "max_surface_variation", "0 to 1/3");
  RequireRange(o.max_view_angle_deg, 0.0, 90.0, "max_view_angle_deg", "0 to 90 degrees");
  RequireRange(o.contact_force_threshold, 0.0, 1e6, "contact_force_threshold", "0 to 1e6 N");
  RequireRange(o.tool_radius, 0.0, 1.0, "tool_radius", "0 to 1 m");
  RequireRange(o.contact_smoothing_radius, 0.0, 1.0, "contact_smoothing_radius", "0 to 1 m");
  RequireRange(o.contact_max_spread_deg, 0.0, 180.0, "contact_max_spread_deg", "0 to 180 degrees");
}

nlohmann::json PerceptionOptions::ToJson() const {
  return {
      {"roi_min", PointJson(roi_min)},
      {"roi_max", PointJson(roi_max)},
      {"fusion", fusion.ToJson()},
      {"registration_max_distance", registration_max_distance},
      {"registration_max_correction", registration_max_correction},
      {"registration_max_rotation_deg", registration_max_rotation_deg},
      {"edge_jump_ratio", edge_jump_ratio},
      {"remove_table", remove_table},
      {"plane_distance", plane_distance},
      {"min_plane_fraction", min_plane_fraction},
      {"min_table_majority", min_table_majority},
      {"plane_max_iterations", plane_max_iterations},
      {"plane_sample_points", plane_sample_points},
      {"seed", PointJson(seed)},
      {"cluster_tolerance", cluster_tolerance},
      {"min_cluster_points", min_cluster_points},
      {"outlier_neighbours", outlier_neighbours},
      {"outlier_stddev", outlier_stddev},
      {"voxel_size", voxel_size},
      {"normal_smoothing_px", normal_smoothing_px},
      {"rim_px", rim_px},
      {"normal_neighbours", normal_neighbours},
      {"max_surface_variation", max_surface_variation},
      {"max_view_angle_deg", max_view_angle_deg},
      {"viewpoint", PointJson(viewpoint)},
      {"contact_force_threshold", contact_force_threshold},
      {"tool_radius", tool_radius},
      {"contact_smoothing_radius", contact_smoothing_radius},
      {"contact_max_spread_deg", contact_max_spread_deg},
  };
}

}  // namespace glide
