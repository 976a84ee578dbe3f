# Tests: GoogleTest binaries discovered by CTest, plus the command-line end-to-end script.
# Labels: unit, conformance (CPU vs Vulkan), e2e, slow.
include(GoogleTest)
# The e2e scripts' time limits, scaled for instrumented builds (scripts/test.sh --sanitize
# sets 5: the sanitizers slow kdsm's own code 3–5×).
set(KDSM_TEST_TIMEOUT_SCALE 1 CACHE STRING "factor on the e2e tests' time limits")

# e2e.NAME: tests/e2e_NAME.sh run on the kdsm binary, label e2e, SECONDS (scaled) at most.
function(kdsm_e2e name seconds)
  add_test(NAME e2e.${name} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e_${name}.sh $<TARGET_FILE:kdsm>)
  math(EXPR limit "${seconds} * ${KDSM_TEST_TIMEOUT_SCALE}")
  # No COST to start these first: tried, with no gain (ctest 538 s with it, 499 and 535 s
  # without; this VM drifts ~20 %), and the two longest scripts then share the two cores.
  # The scripts load the sample KDSM built once per run (fixture.sample_kdsm, below) where
  # they only need a model, instead of each building its own (~35 s each, 5× sanitized).
  set_tests_properties(e2e.${name} PROPERTIES LABELS e2e TIMEOUT ${limit} FIXTURES_REQUIRED sample_kdsm
    ENVIRONMENT "KDSM_E2E_LIMIT=${limit};KDSM_E2E_SAMPLE_KDSM=${sample_kdsm_dir}/model.kdsm")
endfunction()

if(NOT KDSM_VULKAN)
  message(WARNING "KDSM_VULKAN is OFF: the test suite needs the Vulkan backend; tests skipped")
  return()
endif()

# The sample KDSM, built once per CTest run by the CLI (fixture.sample_kdsm). The tests of
# the stages after the build load it instead of building it in every test process
# (tests/kdsm_fixture.h); SampleKdsmFixture.* checks it is the model they would build.
set(sample_kdsm_dir ${CMAKE_CURRENT_BINARY_DIR}/fixture_sample_kdsm)
add_test(NAME fixture.sample_kdsm COMMAND kdsm build --sample --out ${sample_kdsm_dir})
set_tests_properties(fixture.sample_kdsm PROPERTIES FIXTURES_SETUP sample_kdsm LABELS unit)
set(uses_sample_kdsm FIXTURES_REQUIRED sample_kdsm
  ENVIRONMENT KDSM_TEST_SAMPLE_KDSM=${sample_kdsm_dir}/model.kdsm)

# How the GoogleTest binaries appear in CTest. "test" (the default): one CTest test per
# GoogleTest test (gtest_discover_tests), each in its own process. "binary": one CTest test
# per binary and filter, all its tests in one process, so what a binary's tests share (the
# mannequin's KDSM, a drape) is made once instead of once per test: the sanitizer suite
# (scripts/test.sh --sanitize) runs this way, where that setup costs most.
set(KDSM_TEST_PER test CACHE STRING "one CTest test per GoogleTest test (test) or per binary (binary)")
set_property(CACHE KDSM_TEST_PER PROPERTY STRINGS test binary)

# kdsm_gtests(TARGET [GROUP NAME] [TEST_FILTER F] [NO_PRETTY_VALUES] [DISCOVERY_TIMEOUT S]
#             [PROPERTIES ...]): TARGET's tests (those F selects) under KDSM_TEST_PER. A
# binary-mode test is named TARGET, or TARGET.NAME where one binary has several filters.
function(kdsm_gtests target)
  cmake_parse_arguments(arg "NO_PRETTY_VALUES" "GROUP;TEST_FILTER;DISCOVERY_TIMEOUT" "PROPERTIES" ${ARGN})
  if(KDSM_TEST_PER STREQUAL "binary")
    set(name ${target})
    if(arg_GROUP)
      set(name ${target}.${arg_GROUP})
    endif()
    set(filter "*")
    if(arg_TEST_FILTER)
      set(filter "${arg_TEST_FILTER}")
    endif()
    add_test(NAME ${name} COMMAND ${target} --gtest_filter=${filter})
    set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 ${arg_PROPERTIES})
    return()
  endif()
  set(extra)
  if(arg_TEST_FILTER)
    list(APPEND extra TEST_FILTER "${arg_TEST_FILTER}")
  endif()
  if(arg_NO_PRETTY_VALUES)
    list(APPEND extra NO_PRETTY_VALUES)
  endif()
  if(arg_DISCOVERY_TIMEOUT)
    list(APPEND extra DISCOVERY_TIMEOUT ${arg_DISCOVERY_TIMEOUT})
  endif()
  gtest_discover_tests(${target} ${extra} PROPERTIES SKIP_RETURN_CODE 77 ${arg_PROPERTIES})
endfunction()

# GoogleTest's main with the skip rule of test_policy.h: a binary whose tests all skipped
# exits 77 (CTest: Skipped, SKIP_RETURN_CODE below), or 1 under CI.
add_library(kdsm_gtest_main STATIC gtest_main.cpp)
target_link_libraries(kdsm_gtest_main PUBLIC GTest::gtest kdsm_base)

function(kdsm_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE kdsm_core kdsm_kernels kdsm_gtest_main)
endfunction()

kdsm_test(test_lbs)
kdsm_gtests(test_lbs GROUP unit TEST_FILTER "LbsCpu.*:LbsInput.*:LbsBackend.*"
  PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_lbs GROUP conformance TEST_FILTER "*LbsConformance.*:LbsChunking.*"
  NO_PRETTY_VALUES PROPERTIES LABELS conformance DISCOVERY_TIMEOUT 60)

kdsm_test(test_vk_runtime)
kdsm_gtests(test_vk_runtime TEST_FILTER "VkRuntime.*"
  PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

kdsm_test(test_skeleton)
kdsm_gtests(test_skeleton PROPERTIES LABELS unit)
kdsm_test(test_topology)
kdsm_gtests(test_topology PROPERTIES LABELS unit)
kdsm_test(test_io)
kdsm_gtests(test_io PROPERTIES LABELS unit)

# No Vulkan driver visible: the runtime reports why, `auto` falls back to the CPU, and the
# Vulkan tests skip with the reason instead of failing.
set(no_driver "VK_DRIVER_FILES=/nonexistent/kdsm_no_driver.json;KDSM_EXPECT_NO_DEVICE=1")
add_test(NAME no_device.runtime COMMAND test_vk_runtime --gtest_filter=NoDevice.*)
add_test(NAME no_device.conformance_skips
  COMMAND test_lbs --gtest_filter=Grid/LbsConformance.MatchesTheCpuOracle/V64_B7_K4:LbsChunking.*)
set_tests_properties(no_device.runtime no_device.conformance_skips PROPERTIES
  ENVIRONMENT "${no_driver}" LABELS unit)
set_tests_properties(no_device.conformance_skips PROPERTIES
  PASS_REGULAR_EXPRESSION "SKIPPED.*no Vulkan device: no Vulkan driver"
  FAIL_REGULAR_EXPRESSION "FAILED")

# The skip rule (test_policy.h, gtest_main.cpp): under CI a missing device fails the tests
# that need it, and a binary whose tests all skipped fails; outside CI it is reported as
# skipped (exit 77), not passed.
set(expect_exit ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.sh)
add_test(NAME no_device.required_fails
  COMMAND env CI=true VK_DRIVER_FILES=/nonexistent/kdsm_no_driver.json ${expect_exit} 1
          "no Vulkan device: no Vulkan driver.*required: CI is set" --
          $<TARGET_FILE:test_lbs> --gtest_filter=Grid/LbsConformance.MatchesTheCpuOracle/V64_B7_K4:LbsChunking.*)
add_test(NAME skip_rule.all_skipped_fails_under_ci
  COMMAND env CI=true ${expect_exit} 1 "FAILED: 2 tests run, all skipped, and CI is set" --
          $<TARGET_FILE:test_vk_runtime> --gtest_filter=NoDevice.*)
add_test(NAME skip_rule.all_skipped_fails_when_required
  COMMAND env -u CI KDSM_REQUIRE_DEVICE=1 ${expect_exit} 1 "FAILED: 2 tests run, all skipped, and KDSM_REQUIRE_DEVICE=1" --
          $<TARGET_FILE:test_vk_runtime> --gtest_filter=NoDevice.*)
add_test(NAME skip_rule.all_skipped_is_a_skip_outside_ci
  COMMAND env -u CI -u KDSM_REQUIRE_DEVICE ${expect_exit} 77 "2 tests run, all skipped \\(exit 77" --
          $<TARGET_FILE:test_vk_runtime> --gtest_filter=NoDevice.*)
add_test(NAME skip_rule.empty_filter_fails_under_ci
  COMMAND env CI=true ${expect_exit} 1 "FAILED: 0 tests run" --
          $<TARGET_FILE:test_vk_runtime> --gtest_filter=NoSuchTest.*)
set_tests_properties(no_device.required_fails skip_rule.all_skipped_fails_under_ci
  skip_rule.all_skipped_fails_when_required skip_rule.all_skipped_is_a_skip_outside_ci
  skip_rule.empty_filter_fails_under_ci PROPERTIES LABELS unit)

# The discrete-GPU memory path (device-local buffers, staging copies, transfer barriers)
# on lavapipe: every LBS conformance case of one size row and the chunking tests again.
add_test(NAME staging.lbs_conformance
  COMMAND test_lbs --gtest_filter=*LbsConformance*V10007*:LbsChunking.*:-*LargerThanOneBinding*)
add_test(NAME staging.vk_runtime COMMAND test_vk_runtime --gtest_filter=VkRuntime.*)
set_tests_properties(staging.lbs_conformance staging.vk_runtime PROPERTIES
  ENVIRONMENT "KDSM_VK_FORCE_STAGING=1" LABELS conformance SKIP_RETURN_CODE 77)

# bench/gpu_suite.sh, the device machine's one script, at its --quick size on lavapipe, so
# it cannot rot: every conformance test again (from CTest's own list), each benchmark's
# smallest case on both backends, summary.md. ~2 min here.
if(KDSM_BUILD_BENCH)
  add_test(NAME gpu_suite.quick
    COMMAND env KDSM_GPU_SUITE_KEEP_DRIVER=1 bash ${CMAKE_SOURCE_DIR}/bench/gpu_suite.sh --quick
            --build ${CMAKE_BINARY_DIR} --out ${CMAKE_CURRENT_BINARY_DIR}/gpu_suite_quick)
  set_tests_properties(gpu_suite.quick PROPERTIES LABELS e2e TIMEOUT 600 FIXTURES_REQUIRED sample_kdsm)
endif()

kdsm_e2e(cli 500)
# generate: ~200 s alone, 480 s beside e2e.cli in the fresh-clone CI of 2026-12-22 (its
# limit was 600): 900 keeps a slow VM day from failing it.
kdsm_e2e(generate 900)
kdsm_e2e(bad_input 300)
kdsm_e2e(faults 300)
# slurm: a single-node Slurm on the loopback runs the README's job array (issue 21).
kdsm_e2e(slurm 600)

kdsm_test(test_gltf)
kdsm_gtests(test_gltf PROPERTIES LABELS unit)
kdsm_test(test_mannequin)
kdsm_gtests(test_mannequin PROPERTIES LABELS unit)
kdsm_test(test_level_set)
kdsm_gtests(test_level_set PROPERTIES LABELS unit)
kdsm_test(test_red_green)
kdsm_gtests(test_red_green PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_tet_weights)
kdsm_gtests(test_tet_weights PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_build)
kdsm_gtests(test_build PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
if(KDSM_WITH_TETGEN)
  kdsm_test(test_tetgen)
  kdsm_gtests(test_tetgen PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
endif()
kdsm_test(test_tshirt)
kdsm_gtests(test_tshirt PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_pose_sampler)
kdsm_gtests(test_pose_sampler PROPERTIES LABELS unit)
kdsm_test(test_pixel_image)
kdsm_gtests(test_pixel_image PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_bvh)
kdsm_gtests(test_bvh PROPERTIES LABELS unit)
kdsm_test(test_drape)
kdsm_gtests(test_drape PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_sim)
kdsm_gtests(test_sim PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_ground_truth)
kdsm_gtests(test_ground_truth GROUP unit TEST_FILTER "-SampleGroundTruth.*" PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_ground_truth GROUP slow TEST_FILTER "SampleGroundTruth.*" PROPERTIES ${uses_sample_kdsm} LABELS slow
  DISCOVERY_TIMEOUT 60)
kdsm_test(test_mesh_render)
target_link_libraries(test_mesh_render PRIVATE PNG::PNG)  # libpng's reader checks write_png
kdsm_gtests(test_mesh_render PROPERTIES LABELS unit)
kdsm_test(test_cloth_import)
kdsm_gtests(test_cloth_import PROPERTIES LABELS unit)
kdsm_test(test_point_in_tet)
kdsm_gtests(test_point_in_tet GROUP unit TEST_FILTER "PointInTet.*"
  PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_point_in_tet GROUP conformance TEST_FILTER "PointInTetConformance.*"
  PROPERTIES ${uses_sample_kdsm} LABELS conformance DISCOVERY_TIMEOUT 60)
# The Vulkan point-in-tet through staging buffers (the discrete-GPU memory path).
add_test(NAME staging.point_in_tet_conformance
  COMMAND test_point_in_tet --gtest_filter=PointInTetConformance.*:-*SampleKdsm*)
set_tests_properties(staging.point_in_tet_conformance PROPERTIES
  ENVIRONMENT "KDSM_VK_FORCE_STAGING=1" LABELS conformance SKIP_RETURN_CODE 77)
kdsm_test(test_embed)
kdsm_gtests(test_embed PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_method2)
kdsm_gtests(test_method2 GROUP unit TEST_FILTER "Method2.*" PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_method2 GROUP conformance TEST_FILTER "Method2Conformance.*"
  PROPERTIES LABELS conformance DISCOVERY_TIMEOUT 60)
# Method 2's device frames through staging buffers (the discrete-GPU memory path).
add_test(NAME staging.method2_conformance COMMAND test_method2 --gtest_filter=Method2Conformance.*)
set_tests_properties(staging.method2_conformance PROPERTIES
  ENVIRONMENT "KDSM_VK_FORCE_STAGING=1" LABELS conformance SKIP_RETURN_CODE 77)
kdsm_test(test_poisson_jacobi)
kdsm_gtests(test_poisson_jacobi GROUP unit TEST_FILTER "PoissonJacobi.*"
  PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_poisson_jacobi GROUP conformance TEST_FILTER "PoissonJacobiConformance.*"
  PROPERTIES LABELS conformance DISCOVERY_TIMEOUT 60)
# The Vulkan Jacobi solve through staging buffers (the discrete-GPU memory path).
add_test(NAME staging.poisson_jacobi_conformance
  COMMAND test_poisson_jacobi --gtest_filter=PoissonJacobiConformance.*)
set_tests_properties(staging.poisson_jacobi_conformance PROPERTIES
  ENVIRONMENT "KDSM_VK_FORCE_STAGING=1" LABELS conformance SKIP_RETURN_CODE 77)
kdsm_test(test_hybrid)
kdsm_test(test_generate_parts)
kdsm_gtests(test_generate_parts PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_hybrid PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_test(test_conv_transpose)
kdsm_gtests(test_conv_transpose GROUP unit TEST_FILTER "ConvTranspose.*"
  PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_gtests(test_conv_transpose GROUP conformance TEST_FILTER "*ConvConformance.*:ConvChunking.*"
  PROPERTIES LABELS conformance DISCOVERY_TIMEOUT 60)
kdsm_test(test_net)
if(KDSM_WITH_TORCH)
  target_link_libraries(test_net PRIVATE kdsm_torch)
endif()
kdsm_gtests(test_net PROPERTIES LABELS unit DISCOVERY_TIMEOUT 120)
kdsm_test(test_infer)
kdsm_gtests(test_infer PROPERTIES ${uses_sample_kdsm} LABELS unit DISCOVERY_TIMEOUT 60)
kdsm_e2e(net 600)
