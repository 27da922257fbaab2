#pragma once
// Synthetic Kinect V2 captures (`glide synth`): a workpiece mesh on a table, rendered by
// casting one ray per pixel through MeshScene, with a time-of-flight noise model, plus
// taught contacts of a ball tool hand-guided in raster strokes over the workpiece's face.
// Everything is in the robot base frame [m]; the table is the plane z = table_z.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "io/capture.h"
#include "io/geometry.h"

namespace glide::synth {

/// The start and target of the paper's experiment (its Section 4), base frame [m].
inline const Eigen::Vector3d kPaperStart{0.356, -0.100, 0.37};
inline const Eigen::Vector3d kPaperTarget{0.356, 0.040, 0.315};

/// Time-of-flight depth noise. Range noise std:
///   sigma = min(sigma_max, sigma_ref * (z / reference_depth)^2 * (1 + incidence_gain * tan^2(theta)))
/// with z the depth and theta the angle between the ray and the surface normal.
struct NoiseOptions {
  bool enabled = true;              // false: ideal depth, only 1 mm quantisation
  double sigma_ref_m = 0.0012;      // [m] at reference depth, normal incidence
  double reference_depth_m = 0.8;   // [m]
  double incidence_gain = 0.25;     // [-]
  double sigma_max_m = 0.003;       // [m]
  double dropout_rate = 0.004;      // [-] pixels lost at random
  double max_incidence_deg = 78.0;  // [deg] beyond: no reading (grazing)
  double flying_pixel_rate = 0.6;   // [-] chance an edge pixel mixes fore- and background
  double edge_jump_m = 0.015;       // [m] depth step between neighbours that makes an edge
  double min_depth_m = 0.5;         // [m] Kinect V2 working range
  double max_depth_m = 4.5;         // [m]

  /// @throws InputError naming the bad field ("noise.<field>") and its range.
  void Validate() const;
  /// Every field under its own name, plus `model`: the noise formula in words.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// Camera above the table looking down obliquely at the workpiece.
struct CameraPlacement {
  double distance_m = 0.75;     // [m] from the workpiece's centre (raised for large meshes)
  double elevation_deg = 58.0;  // [deg] above the table plane
  double azimuth_deg = 20.0;    // [deg] about +z, from +x

  /// @throws InputError naming the bad field ("camera.<field>") and its range.
  void Validate() const;
  /// Every field under its own name.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// Hand-guided raster strokes of a ball tool over the face (surface normal within
/// max_slope_deg of +z).
struct ContactOptions {
  double tool_radius_m = 0.005;      // [m]
  double stroke_spacing_m = 0.012;   // [m] between strokes
  double sample_spacing_m = 0.002;   // [m] along a stroke
  double speed_m_s = 0.05;           // [m/s] along a stroke
  double force_min_N = 5.0;          // [N]
  double force_max_N = 15.0;         // [N]
  double force_noise_N = 0.5;        // [N] std of the magnitude noise
  double direction_noise_deg = 3.0;  // [deg] std of the direction noise
  double lift_m = 0.015;             // [m] lift between strokes (out of contact)
  double max_slope_deg = 50.0;       // [deg]
  double edge_margin_m = 0.004;      // [m] strokes keep this far inside the face
  int max_rows = 4000;

  /// @throws InputError naming the bad field ("contacts.<field>") and its range.
  void Validate() const;
  /// Every field under its own name.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// How a mesh file is placed on the table (scene "mesh"): rotated so `up` points along +z,
/// then turned by yaw_deg about z, scaled by `scale` about its centre, then moved onto the
/// table (centred at (0.40, 0.0), its lowest point at the table).
struct MeshPlacement {
  std::string up = "auto";  // auto (the area-weighted mean normal), +x, -x, +y, -y, +z or -z
  double yaw_deg = 0.0;     // [deg] about the vertical, after the up rotation
  double scale = 1.0;       // [-] e.g. 0.001 for a mesh in millimetres

  /// @throws InputError naming the bad field and what it accepts.
  void Validate() const;
  /// Every field under its own name.
  [[nodiscard]] nlohmann::json ToJson() const;
};

struct SynthOptions {
  std::string scene = "mirror";      // mirror, plane, wave, or mesh (then mesh_path)
  std::filesystem::path mesh_path;   // PLY mesh for scene == "mesh"
  MeshPlacement mesh;                // how the mesh is placed
  std::uint64_t seed = 1;
  int frames = 1;                    // frames of the view, each with its own noise and dropouts (> 1: depth/)
  int views = 1;                     // views around the workpiece (> 1: views/view0, ...), see SynthesizeViews
  double extrinsic_error_mm = 0.0;   // [mm] every view but the first records its camera centre this far off
  double extrinsic_error_deg = 0.0;  // [deg] ... and its orientation turned by this much
  NoiseOptions noise;
  CameraPlacement camera;
  ContactOptions contacts;
  bool distortion = true;            // write the iai_kinect2 distortion and render through it
  double table_half_size_m = 0.6;    // [m] the table is a square of this half size

  /// Checks every field, the nested options' included, before any mesh is read.
  /// @throws InputError naming the bad field and its range.
  void Validate() const;
  /// Every field for scene.json's provenance: `scene`, `mesh` (mesh_path), `mesh_placement`,
  /// `seed`, `frames`, `views`, `extrinsic_error_mm`, `extrinsic_error_deg`, `noise`, `camera`, `contacts`, `distortion`, `table_half_size_m`, the nested
  /// options as their own ToJson() gives them.
  [[nodiscard]] nlohmann::json ToJson() const;
};

/// The workpiece of a scene and where it stands.
struct SceneGeometry {
  std::string name;
  TriangleMesh workpiece;            // base frame, outward winding
  double table_z_m = 0.0;            // [m]
  Eigen::Vector3d look_at = Eigen::Vector3d::Zero();
  nlohmann::json extra = nlohmann::json::object();  // scene-specific facts for scene.json
};

/// Per-pixel ground truth kept beside the rendered frame (row-major, width*height).
enum PixelFlag : std::uint8_t {
  kPixelDropout = 1,
  kPixelGrazing = 2,
  kPixelFlying = 4,
  kPixelOutOfRange = 8,
};
enum PixelLabel : std::uint8_t { kLabelNone = 0, kLabelTable = 1, kLabelWorkpiece = 2 };

struct SynthCapture {
  SceneGeometry scene;
  CameraIntrinsics camera;
  Eigen::Isometry3d T_base_camera = Eigen::Isometry3d::Identity();  // the pose rendered from
  // What extrinsics.json records: T_base_camera, or (a view with an injected hand-eye error)
  // its centre moved and its orientation turned (SynthesizeViews).
  std::optional<Eigen::Isometry3d> recorded_T_base_camera;
  std::vector<DepthImage> frames;        // SynthOptions::frames frames of the one view
  TriangleMesh table;
  std::vector<ContactSample> contacts;
  std::vector<std::uint8_t> in_contact;  // per contact row: 1 when the tool touches
  std::vector<float> ideal_z;            // [m] noiseless depth, NaN where no hit
  std::vector<float> sigma;              // [m] the noise std used at each pixel (range)
  std::vector<std::uint8_t> label;       // PixelLabel
  std::vector<std::uint8_t> flags;       // PixelFlag bits of the first frame
  nlohmann::json scene_json;             // what scene.json holds
};

/// Kinect V2 depth intrinsics of iai_kinect2's calibration 196605135147 (512 x 424).
CameraIntrinsics KinectV2Intrinsics(bool with_distortion);

/// The mirror: a convex freeform shell, rounded-rectangle outline 0.12 (x) by 0.20 (y) m,
/// placed so that kPaperTarget lies on its face and kPaperStart is above it.
SceneGeometry MirrorScene();
/// A flat plate tilted toward the camera.
SceneGeometry PlaneScene();
/// A smooth non-convex (wavy) patch on a block.
SceneGeometry WaveScene();
/// Any mesh, placed as `placement` says (by default oriented so its mean normal points up),
/// centred at (0.40, 0.0), resting on the table at z = 0.0; the winding is turned outward-up
/// when its mean normal points down after the rotation. @throws InputError if the file
/// cannot be read, `placement` is invalid or the placed mesh is not 1 mm to 3 m across.
SceneGeometry MeshFileScene(const std::filesystem::path& path, const MeshPlacement& placement = {});
/// Dispatches on options.scene. @throws InputError on an unknown scene name.
SceneGeometry MakeScene(const SynthOptions& options);

/// Camera pose from the placement, looking at `look_at` from above (OpenCV camera axes:
/// x right, y down, z forward).
Eigen::Isometry3d PlaceCamera(const CameraPlacement& placement, const Eigen::Vector3d& look_at);

/// Renders the capture in memory. @throws InputError on bad options.
SynthCapture Synthesize(const SynthOptions& options);
/// Same with an already built scene.
SynthCapture Synthesize(const SynthOptions& options, SceneGeometry scene);

/// options.views views of one scene (options.views = 1: the one capture Synthesize gives).
/// View v looks from azimuth camera.azimuth_deg + v 360 / K at the same elevation and
/// distance, rendered with its own noise (seed + 1000003 v; view 0 is Synthesize(options)).
/// Every view but the first records a wrong pose, as a hand-eye calibration does: its
/// centre moved by extrinsic_error_mm in a random direction and its orientation turned by
/// extrinsic_error_deg about a random axis through it (seeded by options.seed).
std::vector<SynthCapture> SynthesizeViews(const SynthOptions& options);

/// A multi-view capture: views/view0, views/view1, ... each a capture folder (depth,
/// camera.json, extrinsics.json as recorded) and, beside views/, truth.ply, contacts.csv
/// and scene.json (the first view's, with `views`: each view's name, azimuth, true
/// T_base_camera and injected error). @throws InputError as WriteCapture.
void WriteViews(const std::filesystem::path& folder, const std::vector<SynthCapture>& views, bool overwrite);

/// Writes depth.png (one frame; depth/000000.png, ... for several), camera.json, extrinsics.json, truth.ply, scene.json, contacts.csv into
/// `folder` (created if missing). @throws InputError if the folder is not empty and
/// !overwrite.
void WriteCapture(const std::filesystem::path& folder, const SynthCapture& capture, bool overwrite);

/// The visible workpiece's interior as the camera saw it, for checks against the truth:
/// every `stride`-th pixel (in u and v) labelled workpiece, with a noiseless depth, whose 8
/// neighbours `margin_px` away are workpiece too, back-projected from ideal_z into the base
/// frame (walls included where the camera saw them).
std::vector<Eigen::Vector3d> VisibleWorkpiecePoints(const SynthCapture& capture, int stride = 2, int margin_px = 4);

}  // namespace glide::synth
