glide_add_test_suite(NAME apps DEPS glide::pipeline glide::cli_common)
