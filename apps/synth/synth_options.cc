// The options of `glide synth`: each struct's validation and its record in scene.json.

#include <algorithm>
#include <cmath>
#include <iterator>
#include <string>

#include <fmt/format.h>

#include "apps/synth/synth.h"
#include "io/error.h"

namespace glide::synth {
namespace {

void Require(bool ok, const std::string& name, double value, const std::string& expected) {
  if (!ok) throw InputError(fmt::format("synth: option {} = {} (expected {})", name, value, expected));
}

// 10 s of a Kinect V2 at 30 Hz: 127 MB of 512 x 424 frames in memory.
constexpr int kMaxFrames = 300;
constexpr int kMaxViews = 12;  // a view every 30 deg

}  // namespace

void NoiseOptions::Validate() const {
  Require(sigma_ref_m >= 0.0 && sigma_ref_m < 0.05, "noise.sigma_ref_m", sigma_ref_m, "0 to 0.05 m");
  Require(reference_depth_m > 0.0, "noise.reference_depth_m", reference_depth_m, "> 0 m");
  Require(incidence_gain >= 0.0, "noise.incidence_gain", incidence_gain, ">= 0");
  Require(sigma_max_m >= 0.0, "noise.sigma_max_m", sigma_max_m, ">= 0 m");
  Require(dropout_rate >= 0.0 && dropout_rate <= 1.0, "noise.dropout_rate", dropout_rate, "0 to 1");
  Require(max_incidence_deg > 0.0 && max_incidence_deg <= 90.0, "noise.max_incidence_deg", max_incidence_deg,
          "0 to 90 deg");
  Require(flying_pixel_rate >= 0.0 && flying_pixel_rate <= 1.0, "noise.flying_pixel_rate", flying_pixel_rate, "0 to 1");
  Require(edge_jump_m > 0.0, "noise.edge_jump_m", edge_jump_m, "> 0 m");
  Require(min_depth_m >= 0.0 && max_depth_m > min_depth_m && max_depth_m <= 65.0, "noise.max_depth_m", max_depth_m,
          "above min_depth_m and at most 65 m");
}

nlohmann::json NoiseOptions::ToJson() const {
  return {{"enabled", enabled},
          {"sigma_ref_m", sigma_ref_m},
          {"reference_depth_m", reference_depth_m},
          {"incidence_gain", incidence_gain},
          {"sigma_max_m", sigma_max_m},
          {"dropout_rate", dropout_rate},
          {"max_incidence_deg", max_incidence_deg},
          {"flying_pixel_rate", flying_pixel_rate},
          {"edge_jump_m", edge_jump_m},
          {"min_depth_m", min_depth_m},
          {"max_depth_m", max_depth_m},
          {"model", "range sigma = min(sigma_max, sigma_ref (z/reference_depth)^2 (1 + incidence_gain tan^2 theta)); "
                    "then 1 mm quantisation"}};
}

void CameraPlacement::Validate() const {
  Require(distance_m > 0.1 && distance_m < 5.0, "camera.distance_m", distance_m, "0.1 to 5 m");
  Require(elevation_deg > 5.0 && elevation_deg < 89.0, "camera.elevation_deg", elevation_deg, "5 to 89 deg");
  Require(std::isfinite(azimuth_deg), "camera.azimuth_deg", azimuth_deg, "a finite angle");
}

nlohmann::json CameraPlacement::ToJson() const {
  return {{"distance_m", distance_m}, {"elevation_deg", elevation_deg}, {"azimuth_deg", azimuth_deg}};
}

void ContactOptions::Validate() const {
  Require(tool_radius_m >= 0.0 && tool_radius_m < 0.1, "contacts.tool_radius_m", tool_radius_m, "0 to 0.1 m");
  Require(stroke_spacing_m > 0.0, "contacts.stroke_spacing_m", stroke_spacing_m, "> 0 m");
  Require(sample_spacing_m > 1e-4, "contacts.sample_spacing_m", sample_spacing_m, "> 0.1 mm");
  Require(speed_m_s > 0.0, "contacts.speed_m_s", speed_m_s, "> 0 m/s");
  Require(force_min_N > 0.0 && force_max_N >= force_min_N, "contacts.force_max_N", force_max_N, ">= force_min_N > 0 N");
  Require(force_noise_N >= 0.0 && force_noise_N <= 100.0, "contacts.force_noise_N", force_noise_N, "0 to 100 N");
  Require(direction_noise_deg >= 0.0 && direction_noise_deg <= 90.0, "contacts.direction_noise_deg", direction_noise_deg,
          "0 to 90 deg");
  Require(lift_m >= 0.0 && lift_m <= 1.0, "contacts.lift_m", lift_m, "0 to 1 m");
  Require(max_slope_deg > 0.0 && max_slope_deg <= 90.0, "contacts.max_slope_deg", max_slope_deg, "0 to 90 deg");
  Require(edge_margin_m >= 0.0 && edge_margin_m <= 0.1, "contacts.edge_margin_m", edge_margin_m, "0 to 0.1 m");
  Require(max_rows >= 0, "contacts.max_rows", max_rows, ">= 0");
}

nlohmann::json ContactOptions::ToJson() const {
  return {{"tool_radius_m", tool_radius_m},       {"stroke_spacing_m", stroke_spacing_m},
          {"sample_spacing_m", sample_spacing_m}, {"speed_m_s", speed_m_s},
          {"force_min_N", force_min_N},           {"force_max_N", force_max_N},
          {"force_noise_N", force_noise_N},       {"direction_noise_deg", direction_noise_deg},
          {"lift_m", lift_m},                     {"max_slope_deg", max_slope_deg},
          {"edge_margin_m", edge_margin_m},       {"max_rows", max_rows}};
}

void MeshPlacement::Validate() const {
  static const char* const kUps[] = {"auto", "+x", "-x", "+y", "-y", "+z", "-z", "x", "y", "z"};
  if (std::find(std::begin(kUps), std::end(kUps), up) == std::end(kUps)) {
    throw InputError(fmt::format("synth: mesh up axis '{}'; expected auto, +x, -x, +y, -y, +z or -z", up));
  }
  if (!std::isfinite(yaw_deg)) {
    throw InputError(fmt::format("synth: mesh yaw {} deg; expected a finite angle", yaw_deg));
  }
  if (!(std::isfinite(scale) && scale > 0.0)) {
    throw InputError(fmt::format("synth: mesh scale {}; expected a finite value > 0", scale));
  }
}

nlohmann::json MeshPlacement::ToJson() const { return {{"up", up}, {"yaw_deg", yaw_deg}, {"scale", scale}}; }

void SynthOptions::Validate() const {
  noise.Validate();
  camera.Validate();
  contacts.Validate();
  Require(table_half_size_m > 0.05, "table_half_size_m", table_half_size_m, "> 0.05 m");
  Require(frames >= 1 && frames <= kMaxFrames, "frames", frames, fmt::format("1 to {} frames", kMaxFrames));
  Require(views >= 1 && views <= kMaxViews, "views", views, fmt::format("1 to {} views", kMaxViews));
  Require(extrinsic_error_mm >= 0.0 && extrinsic_error_mm <= 100.0, "extrinsic_error_mm", extrinsic_error_mm,
          "0 to 100 mm");
  Require(extrinsic_error_deg >= 0.0 && extrinsic_error_deg <= 30.0, "extrinsic_error_deg", extrinsic_error_deg,
          "0 to 30 deg");
  mesh.Validate();
}

nlohmann::json SynthOptions::ToJson() const {
  return {{"scene", scene},
          {"mesh", mesh_path.string()},
          {"mesh_placement", mesh.ToJson()},
          {"seed", seed},
          {"frames", frames},
          {"views", views},
          {"extrinsic_error_mm", extrinsic_error_mm},
          {"extrinsic_error_deg", extrinsic_error_deg},
          {"distortion", distortion},
          {"table_half_size_m", table_half_size_m},
          {"noise", noise.ToJson()},
          {"camera", camera.ToJson()},
          {"contacts", contacts.ToJson()}};
}

}  // namespace glide::synth
