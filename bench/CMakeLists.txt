# Benchmarks (Google Benchmark): each registers the same sizes for both backends
# (BM_x/cpu, BM_x/vk) and prints the vk/cpu ratio after the table.
if(NOT KDSM_VULKAN)
  return()
endif()
add_executable(bench_lbs bench_lbs.cpp)
target_link_libraries(bench_lbs PRIVATE kdsm_core kdsm_kernels benchmark::benchmark)
target_include_directories(bench_lbs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_executable(bench_build bench_build.cpp)
target_link_libraries(bench_build PRIVATE kdsm_core benchmark::benchmark)
add_executable(bench_drape bench_drape.cpp)
target_link_libraries(bench_drape PRIVATE kdsm_core benchmark::benchmark)
