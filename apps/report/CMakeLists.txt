glide_add_library(NAME report DEPS glide::io glide::surface Eigen3::Eigen nlohmann_json::nlohmann_json fmt::fmt)
# Last place FindPlotlyJs() looks for node_modules/plotly.js-dist-min (a build run from elsewhere).
target_compile_definitions(glide_report PRIVATE GLIDE_REPORT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
