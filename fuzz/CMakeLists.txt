# The readers of outside data under test with arbitrary bytes (fuzz_reader.cpp), one
# binary per reader:
#   fuzz_<reader>         libFuzzer targets (KDSM_BUILD_FUZZ, clang; scripts/fuzz.sh builds
#                         the whole tree with -fsanitize=fuzzer-no-link,address,undefined)
#   fuzz_replay_<reader>  the same reader with replay_main.cpp: the seed corpus and the
#                         regression inputs as CTest tests (fuzz.replay.<reader>), any compiler
set(KDSM_FUZZ_READERS gltf bvh obj ply npy kdsm model manifest)
foreach(reader ${KDSM_FUZZ_READERS})
  if(KDSM_BUILD_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
      message(FATAL_ERROR "KDSM_BUILD_FUZZ needs clang (libFuzzer): configure with CXX=clang++")
    endif()
    set(target fuzz_${reader})
    add_executable(${target} fuzz_reader.cpp)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    set(target fuzz_replay_${reader})
    add_executable(${target} fuzz_reader.cpp replay_main.cpp)
    if(KDSM_BUILD_TESTS)
      add_test(NAME fuzz.replay.${reader}
        COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${reader} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${reader})
      set_tests_properties(fuzz.replay.${reader} PROPERTIES LABELS unit)
    endif()
  endif()
  target_compile_definitions(${target} PRIVATE KDSM_FUZZ_READER="${reader}")
  target_link_libraries(${target} PRIVATE kdsm_core kdsm_kernels)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)
endforeach()
