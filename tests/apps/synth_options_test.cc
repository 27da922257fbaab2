// SynthOptions owns its validation and its JSON: every field of it and of its nested options
// is in ToJson() under its own name with its value (scene.json's provenance), and Validate()
// refuses a bad value naming the field and its range.

#include <string>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "apps/synth/synth.h"
#include "io/error.h"
#include "tests/support/json_leaves.h"

namespace glide {
namespace {

using nlohmann::json;

// Every field of SynthOptions and of the options it holds, each with a value none of the
// others has. The structured bindings name them all: a field added to one of the structs
// stops this compiling until it is added here, and then the checks below need its key.
synth::SynthOptions DistinctiveOptions() {
  synth::SynthOptions o;
  auto& [scene, mesh_path, mesh, seed, frames, views, extrinsic_error_mm, extrinsic_error_deg, noise, camera, contacts,
         distortion, table_half_size_m] = o;
  std::tie(scene, mesh_path, seed, frames, views, extrinsic_error_mm, extrinsic_error_deg, distortion,
           table_half_size_m) = std::make_tuple("wave", "part.ply", 77, 9, 3, 2.5, 0.4, false, 0.61);
  auto& [up, yaw_deg, scale] = mesh;
  std::tie(up, yaw_deg, scale) = std::make_tuple("-y", 12.5, 0.002);
  auto& [enabled, sigma_ref_m, reference_depth_m, incidence_gain, sigma_max_m, dropout_rate, max_incidence_deg,
         flying_pixel_rate, edge_jump_m, min_depth_m, max_depth_m] = noise;
  std::tie(enabled, sigma_ref_m, reference_depth_m, incidence_gain, sigma_max_m, dropout_rate, max_incidence_deg,
           flying_pixel_rate, edge_jump_m, min_depth_m, max_depth_m) =
      std::make_tuple(false, 0.0013, 0.81, 0.26, 0.0031, 0.0041, 77.0, 0.59, 0.016, 0.51, 4.4);
  auto& [distance_m, elevation_deg, azimuth_deg] = camera;
  std::tie(distance_m, elevation_deg, azimuth_deg) = std::make_tuple(0.74, 57.0, 21.0);
  auto& [tool_radius_m, stroke_spacing_m, sample_spacing_m, speed_m_s, force_min_N, force_max_N, force_noise_N,
         direction_noise_deg, lift_m, max_slope_deg, edge_margin_m, max_rows] = contacts;
  std::tie(tool_radius_m, stroke_spacing_m, sample_spacing_m, speed_m_s, force_min_N, force_max_N, force_noise_N,
           direction_noise_deg, lift_m, max_slope_deg, edge_margin_m, max_rows) =
      std::make_tuple(0.0051, 0.0121, 0.0021, 0.051, 5.1, 15.1, 0.52, 3.1, 0.0151, 49.0, 0.0043, 3999);
  return o;
}

TEST(SynthOptionsJson, RecordsEveryFieldWithItsValue) {
  const synth::SynthOptions o = DistinctiveOptions();
  EXPECT_NO_THROW(o.Validate());
  const json j = o.ToJson();
  json expected = {{"scene", "wave"}, {"mesh", "part.ply"}, {"seed", 77}, {"frames", 9}, {"views", 3},
                   {"extrinsic_error_mm", 2.5}, {"extrinsic_error_deg", 0.4}, {"distortion", false},
                   {"table_half_size_m", 0.61}};
  expected["mesh_placement"] = {{"up", "-y"}, {"yaw_deg", 12.5}, {"scale", 0.002}};
  expected["noise"] = {{"enabled", false}, {"sigma_ref_m", 0.0013}, {"reference_depth_m", 0.81},
                       {"incidence_gain", 0.26}, {"sigma_max_m", 0.0031}, {"dropout_rate", 0.0041},
                       {"max_incidence_deg", 77.0}, {"flying_pixel_rate", 0.59}, {"edge_jump_m", 0.016},
                       {"min_depth_m", 0.51}, {"max_depth_m", 4.4}, {"model", j.at("noise").at("model")}};
  expected["camera"] = {{"distance_m", 0.74}, {"elevation_deg", 57.0}, {"azimuth_deg", 21.0}};
  expected["contacts"] = {{"tool_radius_m", 0.0051}, {"stroke_spacing_m", 0.0121}, {"sample_spacing_m", 0.0021},
                          {"speed_m_s", 0.051}, {"force_min_N", 5.1}, {"force_max_N", 15.1},
                          {"force_noise_N", 0.52}, {"direction_noise_deg", 3.1}, {"lift_m", 0.0151},
                          {"max_slope_deg", 49.0}, {"edge_margin_m", 0.0043}, {"max_rows", 3999}};
  EXPECT_EQ(j, expected) << j.dump();
  EXPECT_TRUE(j.at("noise").at("model").is_string());  // the noise formula in words, beside the fields
  // 9 top-level values, 3 of the placement, 11 noise fields and its model, 3 camera, 12 contacts.
  EXPECT_EQ(test::CountLeaves(j), 9u + 3u + 12u + 3u + 12u) << j.dump();
}

void ExpectRefused(void (*set)(synth::SynthOptions&), const std::string& field, const std::string& range) {
  synth::SynthOptions o;
  set(o);
  try {
    o.Validate();
    ADD_FAILURE() << field << ": accepted";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("option " + field + " = "), std::string::npos) << message;
    EXPECT_NE(message.find("(expected " + range + ")"), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

TEST(SynthOptionsValidate, RefusesEachContactFieldOutOfRangeNamingItAndTheRange) {
  EXPECT_NO_THROW(synth::SynthOptions{}.Validate());
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.edge_margin_m = -0.001; }, "contacts.edge_margin_m",
                "0 to 0.1 m");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.edge_margin_m = 0.5; }, "contacts.edge_margin_m",
                "0 to 0.1 m");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.force_noise_N = -1.0; }, "contacts.force_noise_N",
                "0 to 100 N");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.direction_noise_deg = 100.0; },
                "contacts.direction_noise_deg", "0 to 90 deg");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.lift_m = -0.01; }, "contacts.lift_m", "0 to 1 m");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.max_slope_deg = 0.0; }, "contacts.max_slope_deg",
                "0 to 90 deg");
  ExpectRefused([](synth::SynthOptions& o) { o.contacts.tool_radius_m = 0.2; }, "contacts.tool_radius_m",
                "0 to 0.1 m");
  ExpectRefused([](synth::SynthOptions& o) { o.noise.dropout_rate = 2.0; }, "noise.dropout_rate", "0 to 1");
  ExpectRefused([](synth::SynthOptions& o) { o.camera.distance_m = 9.0; }, "camera.distance_m", "0.1 to 5 m");
  ExpectRefused([](synth::SynthOptions& o) { o.table_half_size_m = 0.0; }, "table_half_size_m", "> 0.05 m");
}

TEST(SynthOptionsValidate, RefusesABadMeshPlacementNamingIt) {
  synth::SynthOptions o;
  o.mesh.up = "sideways";
  try {
    o.Validate();
    ADD_FAILURE() << "an unknown up axis was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("mesh up axis 'sideways'"), std::string::npos) << e.what();
  }
  o = synth::SynthOptions{};
  o.mesh.scale = 0.0;
  EXPECT_THROW(o.Validate(), InputError);
}

}  // namespace
}  // namespace glide
