glide_add_test_suite(NAME perception DEPS glide::perception glide::synth glide::surface glide_pcl)
