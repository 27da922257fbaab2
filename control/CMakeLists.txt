glide_add_library(NAME control DEPS glide::surface Eigen3::Eigen)
