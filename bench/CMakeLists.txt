# One Google Benchmark executable per bench/*_bench.cc; scripts/bench runs them all.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(glide_${name} ${src})
  target_link_libraries(glide_${name} PRIVATE glide::pipeline libsvm::svm embree glide_pcl benchmark::benchmark benchmark::benchmark_main glide_warnings)
  target_include_directories(glide_${name} PRIVATE ${PROJECT_SOURCE_DIR})
endforeach()
