#pragma once
// The capture folder (docs/formats.md): depth.png (one frame) or depth/ (N >= 1 frames of
// the same view), camera.json, optional extrinsics.json, optional contacts.csv; synthetic
// captures add truth.ply and scene.json.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "io/geometry.h"

namespace glide {

/// Pinhole depth-camera model, as camera.json holds it.
struct CameraIntrinsics {
  int width = 0;   // [px]
  int height = 0;  // [px]
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;  // [px], 0-based pixel centres
  double depth_scale = 0.001;                      // [m per depth unit]
  std::optional<std::array<double, 5>> distortion;  // OpenCV k1, k2, p1, p2, k3
  double depth_offset_m = 0.0;                     // added to every valid depth [m]
};

/// A 16-bit depth image, row-major; 0 means no reading.
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint16_t> data;  // width * height

  [[nodiscard]] std::uint16_t at(int u, int v) const { return data[static_cast<std::size_t>(v) * width + u]; }
};

/// A depth frame in metres, as perception and the observed space read it: z along the
/// optical axis per pixel (depth_scale and depth_offset_m applied), NaN where there is no
/// reading. Fused from several frames (perception/depth_fusion.h) it carries each pixel's
/// standard deviation.
struct DepthMap {
  int width = 0;
  int height = 0;
  std::vector<double> z;     // [m] width * height, row-major; NaN: no reading
  std::vector<float> sigma;  // [m] standard deviation of z per pixel (NaN where no reading); empty: unknown
  int frames = 1;            // how many frames z was fused from

  [[nodiscard]] double at(int u, int v) const { return z[static_cast<std::size_t>(v) * width + u]; }
};

/// One frame's depth in metres: z = d * depth_scale + depth_offset_m where d > 0, NaN where
/// d = 0; no sigma. @throws InputError if depth and camera sizes differ.
DepthMap ToDepthMap(const DepthImage& depth, const CameraIntrinsics& camera);

/// Everything a capture folder holds, loaded and validated. A multi-view capture holds its
/// views (each a capture of one camera pose, in lexical order of their folder names) and no
/// frames or camera of its own; truth, scene and contacts belong to the whole.
struct Capture {
  std::filesystem::path folder;
  std::vector<DepthImage> frames;  // one view, once read: depth.png, or depth/'s frames in lexical order of their names
  std::vector<Capture> views;      // a multi-view capture (views/<name>/): its views
  CameraIntrinsics camera;
  std::optional<Eigen::Isometry3d> T_base_camera;  // from extrinsics.json
  std::optional<std::vector<ContactSample>> contacts;
  std::optional<TriangleMesh> truth;  // synthetic captures: the workpiece alone
  std::optional<nlohmann::json> scene;  // synthetic captures: scene.json
};

/// Reads and validates a whole capture folder: one view (depth.png or depth/, camera.json,
/// ...) or several (views/<name>/, each such a folder; truth.ply, scene.json and contacts.csv
/// beside views/). @throws InputError naming the file: a folder with both views/ and a
/// depth or camera.json of its own, an empty views/, a view that holds views.
Capture ReadCapture(const std::filesystem::path& folder);

/// `folder`/scene.json when it exists. @throws InputError naming it when it cannot be read,
/// is not valid JSON or is not an object.
std::optional<nlohmann::json> ReadSceneJson(const std::filesystem::path& folder);

/// `object`'s tool_radius_m [m] (a scene.json, a model's training, a plan summary), if it has
/// one. @throws InputError "`what` = VALUE; expected ..." when it is not a finite number >= 0.
std::optional<double> RecordedToolRadius(const nlohmann::json& object, const std::string& what);

/// The radius of the ball tool whose centre taught contacts record [m]: `given` (the user's
/// --tool-radius) when set, else `scene`'s tool_radius_m (the scene.json of `folder`, the
/// contacts' folder), else 0. @throws InputError when `given` contradicts the recorded radius
/// or the recorded one is not a finite number >= 0.
double TaughtToolRadius(const std::optional<nlohmann::json>& scene, const std::filesystem::path& folder,
                        std::optional<double> given);

/// Where a capture folder's depth is: `folder`/depth when that is a folder (multi-frame),
/// else `folder`/depth.png (which may not exist).
std::filesystem::path CaptureDepthPath(const std::filesystem::path& folder);
/// Whether `folder` holds a depth capture: a depth.png file, a depth/ folder or a views/ folder.
bool IsCaptureFolder(const std::filesystem::path& folder);

/// A capture folder's depth frames: depth.png, or every `*.png` in depth/ in lexical order
/// of their names (files whose names start with '.' are skipped), each checked against
/// `camera`. @throws InputError naming the file or folder: both depth.png and depth/, an
/// empty depth/, a file in it that is not a .png, a frame that fails ReadDepthPng or does
/// not match the camera.
std::vector<DepthImage> ReadDepthFrames(const std::filesystem::path& folder, const CameraIntrinsics& camera);

/// 16-bit unsigned single-channel PNG. @throws InputError (missing, corrupt, not 16-bit, not 1 channel).
DepthImage ReadDepthPng(const std::filesystem::path& path);
void WriteDepthPng(const std::filesystem::path& path, const DepthImage& image);

/// camera.json. @throws InputError on missing keys, non-finite or non-positive values.
CameraIntrinsics ReadCameraJson(const std::filesystem::path& path);
void WriteCameraJson(const std::filesystem::path& path, const CameraIntrinsics& camera);
/// As above, with a "provenance" block (io/version.h Provenance()) that readers ignore.
void WriteCameraJson(const std::filesystem::path& path, const CameraIntrinsics& camera,
                     const nlohmann::json& provenance);
/// Checks a camera built in memory (positive size and focal lengths, finite values). @throws InputError naming `what`.
void ValidateCamera(const CameraIntrinsics& camera, const std::string& what);

/// extrinsics.json {"T_base_camera": [16 numbers, row-major]}; must be rigid.
Eigen::Isometry3d ReadExtrinsicsJson(const std::filesystem::path& path);
void WriteExtrinsicsJson(const std::filesystem::path& path, const Eigen::Isometry3d& T_base_camera);
/// Checks that T is rigid: finite, last row 0 0 0 1, R^T R = I and det R = +1 within 1e-5.
/// @throws InputError naming `what`.
void ValidateRigid(const Eigen::Matrix4d& T, const std::string& what);

/// Checks that depth and camera agree (sizes). @throws InputError naming `what`.
void ValidateDepthAgainstCamera(const DepthImage& depth, const CameraIntrinsics& camera,
                                const std::filesystem::path& what);

/// Camera-frame ray direction (z = 1) through pixel (u, v), undistorted when the camera
/// has a distortion model: reprojects onto (u, v) within 1e-9 px, or is NaN where the
/// model has no inverse (it folds back before that pixel's radius).
/// @throws InputError if the camera fails ValidateCamera.
Eigen::Vector3d PixelRay(const CameraIntrinsics& camera, double u, double v);

/// PixelRay for every pixel, row-major: 2 x (width*height) holding (x/z, y/z); logs a
/// warning when some pixels have no ray. Compute once per camera and pass to the
/// BackProjectDepth overload below to skip the undistortion.
/// @throws InputError if the camera fails ValidateCamera.
Eigen::Matrix2Xd PixelRays(const CameraIntrinsics& camera);

/// Back-projects every pixel to the camera frame: 3 x (width*height), row-major pixels,
/// NaN where the depth is 0 or the pixel has no ray. Depth is z (along the optical axis) = d * depth_scale + depth_offset_m.
/// Keeps the rays of the last camera it saw (per thread), so repeated frames skip the undistortion.
/// @throws InputError if depth and camera sizes differ.
Eigen::Matrix3Xd BackProjectDepth(const DepthImage& depth, const CameraIntrinsics& camera);
/// As above with precomputed `rays` = PixelRays(camera).
Eigen::Matrix3Xd BackProjectDepth(const DepthImage& depth, const CameraIntrinsics& camera,
                                  const Eigen::Matrix2Xd& rays);
/// As BackProjectDepth(depth, camera) (the same cached rays), written as floats: pixel i's
/// x, y, z at xyz[i * stride + 0, 1, 2] (stride >= 3 floats; 4 for a PCL point cloud's
/// points), NaN where it has no point; returns the number of points. For callers that keep
/// points as floats: no frame of doubles in between (5 MB a Kinect V2 frame).
/// @throws InputError if depth and camera sizes differ.
long long BackProjectDepthInto(const DepthImage& depth, const CameraIntrinsics& camera, float* xyz,
                               std::size_t stride);
/// As above for a depth map (z in metres, NaN or z <= 0: no point): ToDepthMap(depth)
/// back-projects to exactly the same floats as the depth image.
/// @throws InputError if the map's and the camera's sizes differ.
long long BackProjectDepthInto(const DepthMap& depth, const CameraIntrinsics& camera, float* xyz, std::size_t stride);

/// Projects camera-frame points to pixel coordinates (with distortion when given); NaN for
/// points with z <= 0.
Eigen::Vector2d ProjectPoint(const CameraIntrinsics& camera, const Eigen::Vector3d& p_camera);

}  // namespace glide
