# The synthetic-capture accuracy test fits fields to `glide synth` captures through perception.
glide_add_test_suite(NAME surface DEPS glide::surface glide::perception glide::synth libsvm::svm)
# No function in surface/ longer than 100 lines (function_length_check.py, Python).
if(Python3_Interpreter_FOUND)
  file(GLOB_RECURSE surface_code CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/surface/*.cc ${PROJECT_SOURCE_DIR}/surface/*.h)
  add_test(NAME SurfaceFunctionLength.AtMost100Lines
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/function_length_check.py 100 ${surface_code})
endif()
