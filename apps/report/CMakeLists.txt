glide_add_library(NAME report DEPS glide::io glide::surface Eigen3::Eigen)
