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

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GlideDependencies)
include(GlideHelpers)

if(GLIDE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(GLIDE_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(io)
add_subdirectory(surface)
add_subdirectory(perception)
add_subdirectory(planning)
add_subdirectory(control)
add_subdirectory(apps)

if(GLIDE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(GLIDE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
