glide_add_library(NAME perception
  DEPS glide::io Eigen3::Eigen
  PRIVATE_DEPS glide_pcl opencv_core opencv_imgproc spdlog::spdlog fmt::fmt)
