# Every third-party dependency is found once, here, from Debian 12's packages.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgcodecs imgproc calib3d)
find_package(embree 3 REQUIRED)
find_package(hwy REQUIRED)
find_package(TBB REQUIRED)
find_package(CGAL REQUIRED)
find_package(PCL 1.13 REQUIRED COMPONENTS common io filters features search kdtree sample_consensus segmentation)

# libsvm ships no CMake config: an imported target over its header and library.
find_path(LIBSVM_INCLUDE_DIR libsvm/svm.h REQUIRED)
find_library(LIBSVM_LIBRARY svm REQUIRED)
add_library(libsvm::svm UNKNOWN IMPORTED)
set_target_properties(libsvm::svm PROPERTIES
  IMPORTED_LOCATION ${LIBSVM_LIBRARY}
  INTERFACE_INCLUDE_DIRECTORIES ${LIBSVM_INCLUDE_DIR})

# libsvm comes first in every executable's list of shared libraries: libpcl_ml (which PCL's
# segmentation needs) carries its own copy of libsvm 3.11 (pcl/ml/svm.h) and exports the same
# svm_* symbols, and where it is loaded first glide's calls bind to that copy, whose svm_model
# is not the layout of the libsvm header glide compiles against. Named ahead of the objects
# and kept even where --as-needed would drop it, libsvm is the first library that defines
# them, at link time and at load time. tests/apps/cli_test.cc checks where glide's
# svm_train comes from.
string(APPEND CMAKE_EXE_LINKER_FLAGS " -Wl,--push-state,--no-as-needed ${LIBSVM_LIBRARY} -Wl,--pop-state")

# PCL's exported flags and includes, as one target, marked SYSTEM so its warnings stay out.
add_library(glide_pcl INTERFACE)
target_include_directories(glide_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_link_libraries(glide_pcl INTERFACE ${PCL_LIBRARIES})
target_compile_definitions(glide_pcl INTERFACE ${PCL_DEFINITIONS})

if(GLIDE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(GLIDE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
