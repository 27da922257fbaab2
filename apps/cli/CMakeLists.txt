# Every cmd_<name>.cc defines `void glide::cli::Register<Name>(CLI::App&)`; the list of
# registrations is generated from the file names, so adding a subcommand is adding a file.
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cc)
set(register_lines "")
foreach(src ${command_sources})
  get_filename_component(stem ${src} NAME_WE)
  string(REGEX REPLACE "^cmd_" "" name ${stem})
  # snake_case file name -> CamelCase function name
  string(REPLACE "_" ";" parts ${name})
  set(camel "")
  foreach(part ${parts})
    string(SUBSTRING ${part} 0 1 first)
    string(TOUPPER ${first} first)
    string(SUBSTRING ${part} 1 -1 rest)
    string(APPEND camel "${first}${rest}")
  endforeach()
  string(APPEND register_lines "GLIDE_COMMAND(${camel})\n")
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/commands.inc CONTENT "${register_lines}")

# The shared CLI pieces (common options, --config expansion) are a small library of their
# own so that the config-file fuzz target and the tests call them without a process.
add_library(glide_cli_common STATIC cli_common.cc)
add_library(glide::cli_common ALIAS glide_cli_common)
target_include_directories(glide_cli_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(glide_cli_common PUBLIC glide::io CLI11::CLI11 Eigen3::Eigen PRIVATE spdlog::spdlog fmt::fmt yaml-cpp
                      glide_warnings)

add_executable(glide main.cc ${command_sources})
target_include_directories(glide PRIVATE ${CMAKE_CURRENT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
target_link_libraries(glide PRIVATE glide::cli_common glide::pipeline CLI11::CLI11 spdlog::spdlog fmt::fmt yaml-cpp
                      glide_warnings)
