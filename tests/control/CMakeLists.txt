glide_add_test_suite(NAME control DEPS glide::control)
