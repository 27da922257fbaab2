glide_add_test_suite(NAME planning DEPS glide::planning glide::perception)
