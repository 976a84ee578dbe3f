# The readers of outside data under test with arbitrary bytes (fuzz_reader.cpp):
#   fuzz_<reader>  libFuzzer targets, one per reader (KDSM_BUILD_FUZZ, clang; scripts/fuzz.sh
#                  builds kdsm_io, the readers, with -fsanitize=fuzzer-no-link,address,undefined)
#   sanitized_test_{io,bvh,gltf}  the readers' unit tests in that build (KDSM_BUILD_FUZZ)
#   fuzz_replay    the same readers with replay_main.cpp (`fuzz_replay READER PATH...`):
#                  the seed corpus and the regression inputs as CTest tests
#                  (fuzz.replay.<reader>), any compiler
set(KDSM_FUZZ_READERS gltf bvh obj ply npy kdsm model manifest)
if(KDSM_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "KDSM_BUILD_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
  endif()
  foreach(reader ${KDSM_FUZZ_READERS})
    add_executable(fuzz_${reader} fuzz_reader.cpp)
    target_compile_definitions(fuzz_${reader} PRIVATE KDSM_FUZZ_READER="${reader}")
    target_link_options(fuzz_${reader} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${reader} PRIVATE kdsm_io)
    target_include_directories(fuzz_${reader} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  endforeach()
  # The readers' and writers' own unit tests, in the same instrumented build (scripts/fuzz.sh
  # runs them before fuzzing): what of the test suite runs under the sanitizers in CI.
  find_package(GTest REQUIRED)
  foreach(name test_io test_bvh test_gltf)
    add_executable(sanitized_${name} ${PROJECT_SOURCE_DIR}/tests/${name}.cpp ${PROJECT_SOURCE_DIR}/tests/gtest_main.cpp)
    target_link_libraries(sanitized_${name} PRIVATE kdsm_io GTest::gtest)
    target_include_directories(sanitized_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  endforeach()
else()
  add_executable(fuzz_replay fuzz_reader.cpp replay_main.cpp)
  target_link_libraries(fuzz_replay PRIVATE kdsm_io)
  target_include_directories(fuzz_replay PRIVATE ${PROJECT_SOURCE_DIR}/src)
  if(KDSM_BUILD_TESTS)
    foreach(reader ${KDSM_FUZZ_READERS})
      add_test(NAME fuzz.replay.${reader}
        COMMAND fuzz_replay ${reader} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${reader}
                ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${reader})
      set_tests_properties(fuzz.replay.${reader} PROPERTIES LABELS unit)
    endforeach()
  endif()
endif()
