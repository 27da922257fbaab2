# ThreadSanitizer tests, registered only in the GLIDE_TSAN build (label tsan; scripts/test
# --tsan). tsan_test.sh runs each under TSAN_OPTIONS that make any report fail the test;
# tsan.supp holds the suppressions of third-party code TSan cannot see into
# (docs/install.md, "Sanitizers and fuzzing").
add_executable(glide_tsan_concurrent_check concurrent_library_check.cc)
target_link_libraries(glide_tsan_concurrent_check PRIVATE glide::pipeline glide::surface glide::io Eigen3::Eigen fmt::fmt
                      glide_warnings)

set(tsan_test ${CMAKE_CURRENT_SOURCE_DIR}/tsan_test.sh)
add_test(NAME Tsan.ConcurrentLibraryCheck
         COMMAND bash ${tsan_test} library $<TARGET_FILE:glide_tsan_concurrent_check> ${CMAKE_CURRENT_BINARY_DIR}/library)
add_test(NAME Tsan.HarnessCatchesADeliberateRace
         COMMAND bash ${tsan_test} canary $<TARGET_FILE:glide_tsan_concurrent_check> ${CMAKE_CURRENT_BINARY_DIR}/canary)
add_test(NAME Tsan.Batch COMMAND bash ${tsan_test} batch $<TARGET_FILE:glide> ${CMAKE_CURRENT_BINARY_DIR}/batch
                                $<TARGET_FILE:glide_tsan_concurrent_check>)
set_tests_properties(Tsan.ConcurrentLibraryCheck Tsan.HarnessCatchesADeliberateRace Tsan.Batch PROPERTIES LABELS tsan TIMEOUT 1200)
