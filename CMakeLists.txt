cmake_minimum_required(VERSION 3.25)
# C is needed: Debian 12's PCL config pulls in VTK, whose config needs MPI::MPI_C.
project(glide VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(GLIDE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(GLIDE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(GLIDE_BUILD_BENCH "Build the Google Benchmark suite" ON)
option(GLIDE_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
option(GLIDE_TSAN "Build with ThreadSanitizer; only the TSan tests (tests/tsan) are registered" OFF)
# ThreadSanitizer cannot share a process with ASan (GLIDE_SANITIZE, and the fuzz build's).
if(GLIDE_TSAN AND (GLIDE_SANITIZE OR GLIDE_FUZZ))
  message(FATAL_ERROR "GLIDE_TSAN cannot be combined with GLIDE_SANITIZE or GLIDE_FUZZ")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GlideDependencies)
include(GlideHelpers)

# Under ASan, Eigen stops trusting malloc's 16-byte alignment (Eigen/src/Core/util/Memory.h
# tests __SANITIZE_ADDRESS__) and switches to its "handmade" aligned malloc, which stores an
# offset before each block. Debian's PCL is built without ASan and frees or allocates the
# same Eigen-aligned blocks (pcl::PointCloud's points) the plain way, so a sanitized glide
# and an unsanitized PCL would disagree about every such block (ASan reports a
# heap-buffer-overflow in handmade_aligned_free). Both sides use plain malloc: ASan's
# allocator returns 16-byte aligned blocks on x86-64, as glibc does. (The fuzz targets pass
# no Eigen-aligned blocks across PCL: only pcl::PCLPointCloud2, plain std::vectors.)
if(GLIDE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -DEIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_link_options(-fsanitize=address,undefined)
endif()

if(GLIDE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "GLIDE_FUZZ needs clang (CC=clang CXX=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# ThreadSanitizer: -O1 (after the build type's -O2, so it wins) keeps the instrumented code
# fast enough for a batch run and its reports' stacks whole; -g1 (line tables, after the
# build type's -g) gives them their files and lines at a third less build time than -g.
if(GLIDE_TSAN)
  add_compile_options(-fsanitize=thread -O1 -g1 -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

if(GLIDE_BUILD_TESTS OR GLIDE_TSAN)
  enable_testing()
endif()

add_subdirectory(io)
add_subdirectory(surface)
add_subdirectory(perception)
add_subdirectory(planning)
add_subdirectory(control)
add_subdirectory(apps)

# The TSan build registers only its own tests: the whole suite under TSan costs too much.
if(GLIDE_TSAN)
  add_subdirectory(tests/tsan)
elseif(GLIDE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(GLIDE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(GLIDE_FUZZ)
  add_subdirectory(fuzz)
endif()
