# Kernels: one interface per data-parallel kernel, a CPU oracle and a Vulkan twin. Above
# base/ (the error type), below src/; included from the repository root ("kernels/lbs.h").
#   kdsm_kernels_cpu  interfaces, checks, CPU backends; no Vulkan dependency
#   kdsm_kernels_vk   the Vulkan runtime (vk/) and Vulkan backends, shaders embedded
#   kdsm_kernels      the backend factory (kernels.h) over both

add_library(kdsm_kernels_cpu STATIC
  lbs.cpp
  lbs_cpu.cpp
  lbs_compare.cpp
  point_in_tet.cpp
  point_in_tet_cpu.cpp
  poisson_jacobi.cpp
  poisson_jacobi_cpu.cpp
  poisson_direct.cpp
  pd_chebyshev_cpu.cpp
  conv_transpose.cpp
  conv_transpose_cpu.cpp
  uvn.cpp)
# The barycentric formula, the Jacobi sweep and the skinning round every operation as the
# shaders' `precise` expressions do.
set_source_files_properties(point_in_tet.cpp point_in_tet_cpu.cpp poisson_jacobi_cpu.cpp lbs_cpu.cpp
  PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_link_libraries(kdsm_kernels_cpu PUBLIC kdsm_base OpenMP::OpenMP_CXX Threads::Threads Eigen3::Eigen)

add_library(kdsm_kernels STATIC kernels.cpp)
target_link_libraries(kdsm_kernels PUBLIC kdsm_kernels_cpu)

if(KDSM_VULKAN)
  add_library(kdsm_kernels_vk STATIC
    vk/check.cpp
    vk/context.cpp
    vk/buffer.cpp
    vk/pipeline.cpp
    vk/command_stream.cpp
    lbs_vk.cpp
    point_in_tet_vk.cpp
    poisson_jacobi_vk.cpp
    conv_transpose_vk.cpp
    uvn_vk.cpp)
  target_link_libraries(kdsm_kernels_vk PUBLIC kdsm_kernels_cpu Vulkan::Vulkan)
  # Vulkan structs are written `VkX info{VK_STRUCTURE_TYPE_X};`, the rest zeroed.
  target_compile_options(kdsm_kernels_vk PRIVATE -Wno-missing-field-initializers)
  kdsm_embed_shaders(TARGET kdsm_kernels_vk SHADERS
    ${PROJECT_SOURCE_DIR}/compute_shaders/lbs.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/lbs_gather.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/point_in_tet_refit.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/point_in_tet_refit.comp@point_in_tet_refit_count@KDSM_COUNT_INVERTED
    ${PROJECT_SOURCE_DIR}/compute_shaders/point_in_tet_query.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/point_in_tet_scan.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/point_in_tet_prune.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/poisson_jacobi.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/poisson_jacobi_decide.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/conv_transpose.comp
    ${PROJECT_SOURCE_DIR}/compute_shaders/uvn_frames.comp)
  target_link_libraries(kdsm_kernels PUBLIC kdsm_kernels_vk)
  target_compile_definitions(kdsm_kernels PRIVATE KDSM_HAVE_VULKAN)
endif()
