glide_add_test_suite(NAME io DEPS glide::io)
