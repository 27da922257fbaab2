#pragma once
// iai_kinect2's calibration files (OpenCV FileStorage YAML) as a glide camera.

#include <filesystem>
#include <optional>

#include "io/capture.h"

namespace glide {

/// Reads iai_kinect2's `calib_ir.yaml` (`cameraMatrix`, `distortionCoefficients`, both
/// `!!opencv-matrix`) and optionally `calib_depth.yaml` (`depthShift` [mm], stored as
/// depth_offset_m [m]). iai_kinect2 does not record the image size: `width` x `height`
/// (Kinect V2 IR: 512 x 424) are given by the caller. depth_scale is 0.001 (millimetres).
/// @throws InputError naming the file (missing, not FileStorage YAML, missing or malformed key).
CameraIntrinsics ReadIaiKinect2Calibration(const std::filesystem::path& calib_ir,
                                           const std::optional<std::filesystem::path>& calib_depth, int width = 512,
                                           int height = 424);

}  // namespace glide
