glide_add_library(NAME planning DEPS glide::surface Eigen3::Eigen)
