# Helpers every test suite links: temp folders, the real-data folder, running the CLI.
add_library(glide_test_support STATIC support/test_support.cc support/browser.cc)
target_include_directories(glide_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glide_test_support PUBLIC glide::io GTest::gtest fmt::fmt PRIVATE glide_warnings)
target_compile_definitions(glide_test_support PRIVATE
  GLIDE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" GLIDE_BINARY_PATH="$<TARGET_FILE:glide>")
add_dependencies(glide_test_support glide)

# Source checks (Python): the public headers of perception/, surface/, planning/ and control/ include no
# third-party header but Eigen, fmt and nlohmann/json, and name no third-party type.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME PublicHeaders.IncludeNoThirdPartyLibrary
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/public_header_check.py ${PROJECT_SOURCE_DIR}
            perception surface planning control)
endif()

add_subdirectory(io)
add_subdirectory(perception)
add_subdirectory(surface)
add_subdirectory(planning)
add_subdirectory(control)
add_subdirectory(apps)

# No function in perception/ or surface/ longer than 100 lines (tests/check_function_length.py
# takes any folders).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  add_test(NAME FunctionLength.Perception
           COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tests/check_function_length.py --max 100
                   ${PROJECT_SOURCE_DIR}/perception)
  set_tests_properties(FunctionLength.Perception PROPERTIES LABELS unit TIMEOUT ${GLIDE_UNIT_TIMEOUT})
  add_test(NAME FunctionLength.Surface
           COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tests/check_function_length.py --max 100
                   ${PROJECT_SOURCE_DIR}/surface)
  set_tests_properties(FunctionLength.Surface PROPERTIES LABELS unit TIMEOUT ${GLIDE_UNIT_TIMEOUT})
else()
  message(WARNING "no Python 3 interpreter: the function-length check is not registered")
endif()
