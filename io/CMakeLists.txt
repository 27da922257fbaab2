# Build info (version, commit) regenerated on every build, rewritten only when it changes.
set(GLIDE_BUILD_INFO_CC ${CMAKE_CURRENT_BINARY_DIR}/build_info.cc)
add_custom_target(glide_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${GLIDE_BUILD_INFO_CC}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/WriteBuildInfo.cmake
  BYPRODUCTS ${GLIDE_BUILD_INFO_CC}
  COMMENT "glide build info")

glide_add_library(NAME io
  DEPS Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt spdlog::spdlog yaml-cpp
  PRIVATE_DEPS opencv_core opencv_imgcodecs opencv_imgproc opencv_calib3d glide_pcl hwy::hwy)
target_sources(glide_io PRIVATE ${GLIDE_BUILD_INFO_CC})
add_dependencies(glide_io glide_build_info)
