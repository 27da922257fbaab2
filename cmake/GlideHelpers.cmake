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

# CTest labels and timeouts [s] of glide's tests (scripts/test --label selects by label):
#   unit       every test not below: seconds each (the longest about 40 s in Release with
#              two jobs on two cores; the timeouts leave room for the sanitized build)
#   slow       a name holding "Slow": end-to-end runs of the CLI, a minute or more each
#   real-data  a name holding "RealData", or listed in REAL_DATA: reads the captured data
#              GLIDE_REAL_DATA names (skipped when it is unset)
# A test both slow and real-data has both labels and the slow timeout.
set(GLIDE_UNIT_TIMEOUT 300)
set(GLIDE_REAL_DATA_TIMEOUT 600)
set(GLIDE_SLOW_TIMEOUT 1200)

# glide_add_test_suite(NAME <module> DEPS <targets...> [REAL_DATA <Suite.Test>...])
# One GoogleTest executable per test folder (every .cc in it), tests registered with CTest,
# each with the labels and timeout above. REAL_DATA lists the tests that read GLIDE_REAL_DATA
# without "RealData" in their names.
function(glide_add_test_suite)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;REAL_DATA" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  if(NOT sources)
    return()
  endif()
  set(target glide_${ARG_NAME}_tests)
  add_executable(${target} ${sources})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} glide_test_support GTest::gtest GTest::gmock GTest::gtest_main glide_warnings)
  # GoogleTest filters (positive patterns, then '-' and negative ones, ':' between) that
  # split the suite's tests into the four label sets.
  set(real_data "*RealData*")
  set(slow_real_data "*Slow*RealData*:*RealData*Slow*")
  foreach(name IN LISTS ARG_REAL_DATA)
    string(APPEND real_data ":${name}")
    if(name MATCHES "Slow")
      string(APPEND slow_real_data ":${name}")
    endif()
  endforeach()
  glide_discover_tests(${target} "-*Slow*:${real_data}" unit ${GLIDE_UNIT_TIMEOUT})
  glide_discover_tests(${target} "*Slow*-${real_data}" slow ${GLIDE_SLOW_TIMEOUT})
  glide_discover_tests(${target} "${real_data}-*Slow*" real-data ${GLIDE_REAL_DATA_TIMEOUT})
  # Two labels: the semicolon between them passes through four list expansions (this
  # call, gtest_discover_tests, the generated discovery script, its add_command) before it
  # reaches set_tests_properties as one bracket argument, each halving the backslashes.
  glide_discover_tests(${target} "${slow_real_data}" "slow\\\\\\\\\\\\\\\;real-data" ${GLIDE_SLOW_TIMEOUT})
endfunction()

# The tests of `target` that GoogleTest filter `filter` selects, with `labels` and `timeout`.
function(glide_discover_tests target filter labels timeout)
  gtest_discover_tests(${target}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60
    TEST_FILTER "${filter}"
    PROPERTIES LABELS ${labels} TIMEOUT ${timeout})
endfunction()
