glide_add_library(NAME pipeline
  DEPS glide::io glide::perception glide::surface glide::planning glide::control glide::synth glide::report Eigen3::Eigen
  PRIVATE_DEPS TBB::tbb)
