#pragma once
// Internal: the inverse of the camera's distortion model behind PixelRay and PixelRays
// (io/undistort.cc), and OpenCV's cv::undistortPoints, which checks it and is its fallback.

#include <Eigen/Core>

#include "io/capture.h"

namespace glide::internal {

/// A pixel's undistorted ray must reproject onto the pixel within this [px]; three orders
/// below the 1e-6 px the inverse is checked to against OpenCV.
constexpr double kUndistortTolerancePx = 1e-9;

/// Normalized undistorted coordinates (x/z, y/z) of pixels (u0 + i, v0 + j), i < cols,
/// j < rows, row-major, through the inverse of the camera's distortion model (Newton on the
/// forward model, OpenCV for the pixels it leaves unconverged). A pixel whose inverse
/// reprojects off it by more than kUndistortTolerancePx, or lies beyond the radius where
/// the radial distortion stops increasing (the model folds back there), gets NaN, counted
/// in *unresolved. Requires a camera with distortion, ValidateCamera'd.
Eigen::Matrix2Xd UndistortPixelGrid(const CameraIntrinsics& camera, double u0, double v0, int cols, int rows,
                                    Eigen::Index* unresolved = nullptr);

/// cv::undistortPoints iterated to convergence (1e-12 px or 100 fixed-point iterations;
/// its default of 5 is too few near the image corners): pixels (2 x N) to normalized
/// undistorted coordinates, unchecked. The reference the inverse is tested against.
Eigen::Matrix2Xd UndistortOpenCv(const CameraIntrinsics& camera, const Eigen::Matrix2Xd& pixels);

}  // namespace glide::internal
