glide_add_test_suite(NAME surface DEPS glide::surface libsvm::svm)
