# SPDX-License-Identifier: MIT
# libFuzzer targets (clang only), built with ASan + UBSan: -DADAPT3R_BUILD_FUZZERS=ON.
# tools/run_fuzzers.sh builds them and runs each for a bounded time from tests/fuzz/corpus/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ADAPT3R_BUILD_FUZZERS needs clang (libFuzzer); got ${CMAKE_CXX_COMPILER_ID}")
endif()
foreach(target fuzz_safetensors fuzz_json)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE adapt3r::adapt3r adapt3r_dev_flags)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -UNDEBUG -g)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
