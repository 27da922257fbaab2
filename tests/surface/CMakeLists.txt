# The synthetic-capture accuracy test fits fields to `glide synth` captures through perception.
glide_add_test_suite(NAME surface DEPS glide::surface glide::perception glide::synth libsvm::svm TBB::tbb)
