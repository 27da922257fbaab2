# Warnings for glide's own code (third-party headers come in as SYSTEM includes).
add_library(glide_warnings INTERFACE)
target_compile_options(glide_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow=local -Wno-unknown-pragmas)

# glide_add_library(NAME <name> DEPS <targets...>)
# One library per folder: every .cc in the calling folder, alias glide::<name>.
# Includes are rooted at the project root: #include "io/capture.h".
function(glide_add_library)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  if(NOT sources)  # headers only, so far
    add_library(glide_${ARG_NAME} INTERFACE)
    add_library(glide::${ARG_NAME} ALIAS glide_${ARG_NAME})
    target_include_directories(glide_${ARG_NAME} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(glide_${ARG_NAME} INTERFACE ${ARG_DEPS})
    return()
  endif()
  add_library(glide_${ARG_NAME} STATIC ${sources})
  add_library(glide::${ARG_NAME} ALIAS glide_${ARG_NAME})
  target_include_directories(glide_${ARG_NAME} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(glide_${ARG_NAME} PUBLIC ${ARG_DEPS} PRIVATE glide_warnings ${ARG_PRIVATE_DEPS})
endfunction()

# glide_add_test_suite(NAME <module> DEPS <targets...>)
# One GoogleTest executable per test folder (every .cc in it), tests registered with CTest.
function(glide_add_test_suite)
  cmake_parse_arguments(ARG "" "NAME" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  if(NOT sources)
    return()
  endif()
  set(target glide_${ARG_NAME}_tests)
  add_executable(${target} ${sources})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} glide_test_support GTest::gtest GTest::gmock GTest::gtest_main glide_warnings)
  gtest_discover_tests(${target}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60)
endfunction()
