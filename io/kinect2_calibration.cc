#include "io/kinect2_calibration.h"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <opencv2/core.hpp>

#include "io/error.h"

namespace glide {
namespace {

cv::FileStorage OpenStorage(const std::filesystem::path& path) {
  if (!std::filesystem::is_regular_file(path)) throw InputError(fmt::format("{}: file not found", path.string()));
  cv::FileStorage storage;
  try {
    storage.open(path.string(), cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    throw InputError(fmt::format("{}: not an OpenCV FileStorage YAML file ({})", path.string(), e.err));
  }
  if (!storage.isOpened()) {
    throw InputError(fmt::format("{}: not an OpenCV FileStorage YAML file", path.string()));
  }
  return storage;
}

cv::Mat ReadMatrix(const cv::FileStorage& storage, const char* key, const std::filesystem::path& path) {
  const cv::FileNode node = storage[key];
  if (node.empty() || node.isNone()) throw InputError(fmt::format("{}: missing key '{}'", path.string(), key));
  cv::Mat matrix;
  try {
    node >> matrix;
  } catch (const cv::Exception& e) {
    throw InputError(fmt::format("{}: '{}' is not an !!opencv-matrix ({})", path.string(), key, e.err));
  }
  if (matrix.empty()) throw InputError(fmt::format("{}: '{}' is not an !!opencv-matrix", path.string(), key));
  cv::Mat as_double;
  matrix.convertTo(as_double, CV_64F);
  for (int i = 0; i < static_cast<int>(as_double.total()); ++i) {
    if (!std::isfinite(as_double.at<double>(i))) {
      throw InputError(fmt::format("{}: '{}' has a non-finite entry", path.string(), key));
    }
  }
  return as_double;
}

}  // namespace

CameraIntrinsics ReadIaiKinect2Calibration(const std::filesystem::path& calib_ir,
                                           const std::optional<std::filesystem::path>& calib_depth, int width,
                                           int height) {
  CameraIntrinsics camera;
  camera.width = width;
  camera.height = height;
  {
    cv::FileStorage storage = OpenStorage(calib_ir);
    const cv::Mat K = ReadMatrix(storage, "cameraMatrix", calib_ir);
    if (K.rows != 3 || K.cols != 3) {
      throw InputError(fmt::format("{}: 'cameraMatrix' is {}x{}, expected 3x3", calib_ir.string(), K.rows, K.cols));
    }
    if (std::abs(K.at<double>(0, 1)) > 1e-9 || K.at<double>(1, 0) != 0.0 || K.at<double>(2, 0) != 0.0 ||
        K.at<double>(2, 1) != 0.0 || std::abs(K.at<double>(2, 2) - 1.0) > 1e-12) {
      throw InputError(fmt::format("{}: 'cameraMatrix' is not [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)",
                                   calib_ir.string()));
    }
    camera.fx = K.at<double>(0, 0);
    camera.fy = K.at<double>(1, 1);
    camera.cx = K.at<double>(0, 2);
    camera.cy = K.at<double>(1, 2);
    const cv::Mat D = ReadMatrix(storage, "distortionCoefficients", calib_ir);
    if (D.total() < 4 || (D.rows != 1 && D.cols != 1)) {
      throw InputError(fmt::format("{}: 'distortionCoefficients' is {}x{}, expected 1x5 (k1, k2, p1, p2, k3)",
                                   calib_ir.string(), D.rows, D.cols));
    }
    std::array<double, 5> k{};
    for (int i = 0; i < static_cast<int>(D.total()); ++i) {
      const double value = D.at<double>(i);
      if (i < 5) {
        k[static_cast<std::size_t>(i)] = value;
      } else if (value != 0.0) {
        throw InputError(
            fmt::format("{}: 'distortionCoefficients' has {} entries with non-zero ones past the fifth; "
                        "glide supports k1, k2, p1, p2, k3 only",
                        calib_ir.string(), D.total()));
      }
    }
    camera.distortion = k;
  }
  if (calib_depth) {
    cv::FileStorage storage = OpenStorage(*calib_depth);
    const cv::FileNode node = storage["depthShift"];
    if (node.empty() || node.isNone()) {
      throw InputError(fmt::format("{}: missing key 'depthShift'", calib_depth->string()));
    }
    if (!node.isReal() && !node.isInt()) {
      throw InputError(fmt::format("{}: 'depthShift' is not a number (millimetres)", calib_depth->string()));
    }
    const double shift_mm = static_cast<double>(node);
    if (!std::isfinite(shift_mm))
      throw InputError(fmt::format("{}: 'depthShift' is not finite", calib_depth->string()));
    camera.depth_offset_m = shift_mm / 1000.0;
  }
  ValidateCamera(camera, calib_ir.string());
  return camera;
}

}  // namespace glide
