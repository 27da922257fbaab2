glide_add_library(NAME synth DEPS glide::io glide::surface Eigen3::Eigen)
