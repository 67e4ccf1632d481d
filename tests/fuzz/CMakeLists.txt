# SPDX-License-Identifier: MIT
# libFuzzer targets (clang only), built with ASan + UBSan: -DADAPT3R_BUILD_FUZZERS=ON.
# tools/run_tests.sh builds them and runs each for a bounded time from tests/fuzz/corpus/<name>/
# (<name> = the target without its fuzz_ prefix). docs/ci.md lists each target's invariants.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ADAPT3R_BUILD_FUZZERS needs clang (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()
set(ADAPT3R_FUZZ_TARGETS fuzz_safetensors fuzz_json fuzz_config fuzz_model_file fuzz_observation)
foreach(target IN LISTS ADAPT3R_FUZZ_TARGETS)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -UNDEBUG -gline-tables-only)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  # Replay: every committed finding (regressions/<name>/) and every seed, each run once; a
  # crash, sanitizer report or broken invariant fails the test. -runs=0: no mutation.
  string(REGEX REPLACE "^fuzz_" "" name ${target})
  if(ADAPT3R_BUILD_TESTS)
    foreach(kind regressions corpus)
      set(dirs ${CMAKE_CURRENT_SOURCE_DIR}/${kind}/${name})
      if(target STREQUAL "fuzz_observation" AND kind STREQUAL "corpus")
        list(APPEND dirs ${PROJECT_SOURCE_DIR}/data/sample)  # the LIBERO-size seed, not copied
      endif()
      if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${kind}/${name})
        add_test(NAME ${target}_replays_${kind} COMMAND ${target} -runs=0 ${dirs})
        set_tests_properties(${target}_replays_${kind} PROPERTIES
                             ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1;UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
      endif()
    endforeach()
  endif()
endforeach()
