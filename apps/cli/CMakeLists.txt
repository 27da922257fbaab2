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

add_executable(glide main.cc cli_common.cc ${command_sources})
target_include_directories(glide PRIVATE ${CMAKE_CURRENT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
target_link_libraries(glide PRIVATE glide::pipeline CLI11::CLI11 spdlog::spdlog fmt::fmt yaml-cpp glide_warnings)
